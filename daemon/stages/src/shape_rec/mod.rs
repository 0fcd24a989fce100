//! shapeRec (§3, Table 1): photo → fitted faces.
//!
//! For every face: BlazeFace over the detection pyramid (the letterboxed
//! photo and finer levels, [`pyramid`]), a rotated crop around each
//! detection, MediaPipe's 468-vertex face-mesh model on the crop, then (as
//! MediaPipe tracks a face from frame to frame) a second crop from those
//! landmarks and the Face Landmarker's 478-point model on it (the same 468
//! vertices, closer on the eyes and lips, and the irises), so that a turned
//! or tilted face is fitted centred; the points mapped back to photo pixels
//! (x, y, and z in the same units), crops whose face-presence score is low
//! rejected at either pass, a canonical 3D frame, and the subdivided mesh with
//! texture coordinates into the photo.
//!
//! Why two models: the 478-point model's presence score is a poor judge of a
//! crop made from a detection (0.003 on a real face whose crop is 20° off,
//! 0.96 on a badge, in `../shared/photos/group1.jpg`), while the 468-point
//! model's separates faces from clutter on those crops; on a crop made from
//! landmarks the 478-point model's points lie closer to an independent
//! detector's (tests/scripts/landmarks_vs_dlib.py; README).

pub mod blazeface;
pub mod frame;
pub mod pyramid;
pub mod roi;

use std::sync::Arc;

use caric_imaging::{Border, RgbImage, image, warp_affine};
use glam::{Affine2, Vec2, Vec3};

pub use blazeface::Detection;
pub use frame::FaceFrame;
pub use roi::FaceRoi;

use crate::face_topology::{CurveName, FaceTopology, FaceTopologyError, NUM_BASE_VERTICES};
use crate::onnx::{OnnxError, OnnxModel, TensorSpec};

/// Input side of the face-mesh model (the first pass).
pub const MESH_INPUT_SIZE: usize = 192;
/// Input side of the Face Landmarker's model (the refit).
pub const REFIT_INPUT_SIZE: usize = 256;
/// Iris points the refit gives beside the mesh's vertices: each iris's
/// centre, then 4 points on its contour; the subject's right iris first.
pub const NUM_IRIS_POINTS: usize = 10;

const DETECTOR_ONNX: &[u8] = include_bytes!("../../../../models/face_detection_short_range.onnx");
const MESH_ONNX: &[u8] = include_bytes!("../../../../models/face_landmark.onnx");
const REFIT_ONNX: &[u8] = include_bytes!("../../../../models/face_landmarks_detector.onnx");

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeRecOptions {
    /// Detector score (probability) a box needs.
    pub min_detection_score: f32,
    /// Overlap above which detections are merged.
    pub nms_iou: f32,
    /// Face-presence probability a first-pass crop needs.
    pub min_presence: f32,
    /// Face-presence probability the refit needs (the Face Landmarker's own
    /// threshold, 0.5: its scores on good crops are lower than the face-mesh
    /// model's).
    pub min_refit_presence: f32,
    /// Mean distance between corresponding landmarks of two fits, in units
    /// of the larger face's inter-ocular distance, below which they are one
    /// face seen through two detections.
    pub duplicate_distance: f32,
    /// Most faces fitted in one photo (the largest are kept).
    pub max_faces: usize,
    /// Narrowest face (photo pixels) the detection pyramid looks for.
    pub min_face_px: f32,
    /// Refit each face with the Face Landmarker's model from a crop around
    /// its first landmarks.
    pub second_pass: bool,
}

impl Default for ShapeRecOptions {
    /// MediaPipe's detection thresholds (score 0.5, IoU 0.3).
    /// Presence 0.9 rather than MediaPipe's 0.5: faces score logits of 25 to
    /// 32 (probability 1 − 1e-11), while crops of clothing and background
    /// reached 0.79 on the fixtures.
    fn default() -> Self {
        Self {
            min_detection_score: 0.5,
            nms_iou: 0.3,
            min_presence: 0.9,
            min_refit_presence: 0.5,
            duplicate_distance: 0.5,
            max_faces: 16,
            min_face_px: 48.0,
            second_pass: true,
        }
    }
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum ShapeRecError {
    #[error(transparent)]
    Onnx(#[from] OnnxError),
    #[error("{0}")]
    Topology(String),
}

impl From<FaceTopologyError> for ShapeRecError {
    fn from(e: FaceTopologyError) -> Self {
        ShapeRecError::Topology(e.to_string())
    }
}

/// The landmark model's output for one crop, mapped to the photo.
#[derive(Debug, Clone)]
pub struct Landmarks {
    /// Face-presence probability, in [0, 1].
    pub presence: f32,
    /// `#468×3` photo pixels; z negative toward the camera, scaled like x.
    pub vtx2xyz: Vec<[f32; 3]>,
    /// `#10×3`, likewise: the irises ([`NUM_IRIS_POINTS`]) after the refit;
    /// empty from the first pass alone.
    pub irises: Vec<[f32; 3]>,
}

/// How far the anchor ring lies outside the silhouette, in canonical mm.
pub const SKIRT_MM: f32 = 25.0;

/// The face mesh refined for geometry and rendering, with its anchor ring.
#[derive(Debug, Clone)]
pub struct FaceMesh {
    /// `#(V'+R)×3` photo pixels (z as for the landmarks): the refined mesh's
    /// vertices, then the ring's ([`FaceTopology::skirt`]); triangles from
    /// [`FaceTopology::skirted_tri2vtx`], curves in [`FaceTopology::refined`].
    pub vtx2xyz: Vec<[f32; 3]>,
    /// `#(V'+R)×2` texture coordinates into the photo: pixel position divided by
    /// the photo's width and height.
    pub vtx2tex: Vec<[f32; 2]>,
}

/// One fitted face.
#[derive(Debug, Clone)]
pub struct FaceFit {
    pub detection: Detection,
    pub roi: FaceRoi,
    pub landmarks: Landmarks,
    pub frame: FaceFrame,
    pub mesh: FaceMesh,
}

impl FaceFit {
    /// The fit with its landmarks moved to `mesh: #V×3` (the refined mesh
    /// keeps the base vertices first, so M_c's are its first 468), the
    /// irises with their nearest base vertex: how the caricature's
    /// expression is read, as the photo's.
    pub fn with_caricature(&self, mesh: &[[f32; 3]]) -> FaceFit {
        let m = &self.landmarks.vtx2xyz;
        let mut out = self.clone();
        out.landmarks.vtx2xyz = mesh[..m.len()].to_vec();
        for p in &mut out.landmarks.irises {
            let near = (0..m.len())
                .min_by(|&a, &b| {
                    let d = |v: usize| (m[v][0] - p[0]).hypot(m[v][1] - p[1]);
                    d(a).total_cmp(&d(b))
                })
                .expect("a fit has base vertices");
            *p = std::array::from_fn(|k| p[k] + mesh[near][k] - m[near][k]);
        }
        out
    }
}

/// Which face a session is on: its index among the faces found (largest
/// first) and, where it was recorded, its detector box, which finds the face
/// again where the faces are numbered differently (a photo refitted by
/// another version, which may find more faces or size them differently).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceChoice {
    pub index: usize,
    /// `[x_min, y_min, x_max, y_max]` in photo pixels.
    pub bbox: Option<[f32; 4]>,
}

/// Overlap a recorded box needs with a fit's to name it.
pub const MIN_CHOICE_IOU: f32 = 0.3;

/// The fit `choice` names: with a box, the fit whose detection overlaps it
/// most (at least [`MIN_CHOICE_IOU`]), whatever its index; without, the
/// index. `None` when there is no such face.
pub fn choose_face(fits: &[FaceFit], choice: &FaceChoice) -> Option<usize> {
    match choice.bbox {
        None => (choice.index < fits.len()).then_some(choice.index),
        Some(b) => fits
            .iter()
            .map(|f| blazeface::iou(&f.detection.bbox, &b))
            .enumerate()
            .filter(|&(_, iou)| iou >= MIN_CHOICE_IOU)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i),
    }
}

/// Whether `landmarks` (with `frame`) are the face already fitted as `fit`.
fn same_face(fit: &FaceFit, landmarks: &Landmarks, frame: &FaceFrame, max_distance: f32) -> bool {
    let (a, b) = (&fit.landmarks.vtx2xyz, &landmarks.vtx2xyz);
    let mean = a
        .iter()
        .zip(b)
        .map(|(p, q)| Vec2::new(p[0] - q[0], p[1] - q[1]).length())
        .sum::<f32>()
        / a.len() as f32;
    let interocular = frame::INTEROCULAR_MM * fit.frame.scale.max(frame.scale);
    mean < max_distance * interocular
}

/// The resampling map for a model input whose outputs map to the photo by
/// `to_photo`. MediaPipe warps with OpenCV, which puts pixel centres at
/// integer coordinates on both sides, and maps outputs back from the same
/// corners; matching it (its crops are what the models were trained on) means
/// sampling half a pixel off our half-integer centres. Outputs mapped by
/// `to_photo` then come out in our convention, 0.5 px from MediaPipe's
/// reported `x·W`.
fn sampling(to_photo: Affine2) -> Affine2 {
    to_photo * Affine2::from_translation(Vec2::splat(-0.5))
}

fn level_of(win: &pyramid::Window) -> usize {
    match win.source {
        pyramid::Source::Letterbox => 0,
        pyramid::Source::Level { level, .. } => level,
    }
}

/// The Face Landmarker's landmark model (in its `face_landmarker.task`):
/// `input_12` 1×256×256×3 RGB in [0, 1] → `Identity` 1×1×1×1434 (478 × xyz in
/// crop pixels: the 468 mesh vertices, then the irises), `Identity_1`
/// 1×1×1×1 (presence logit), `Identity_2` 1×1 (unused).
pub fn load_refit_model() -> Result<OnnxModel, OnnxError> {
    OnnxModel::load(
        "models/face_landmarks_detector.onnx",
        REFIT_ONNX,
        &[TensorSpec {
            name: "input_12",
            shape: &[1, 256, 256, 3],
        }],
        &[
            TensorSpec {
                name: "Identity",
                shape: &[1, 1, 1, 1434],
            },
            TensorSpec {
                name: "Identity_1",
                shape: &[1, 1, 1, 1],
            },
            TensorSpec {
                name: "Identity_2",
                shape: &[1, 1],
            },
        ],
    )
}

/// A landmark model whose input is `n×n` RGB in [0, 1] and whose first two
/// outputs are xyz per point (crop pixels) and the presence logit, on the
/// crop `roi`: the points in photo pixels, the first 468 the mesh's.
fn run_landmarks(model: &mut OnnxModel, n: usize, photo: &RgbImage, roi: &FaceRoi) -> Result<Landmarks, ShapeRecError> {
    let crop_to_photo = roi.crop_to_photo(n);
    let mut input = warp_affine(photo, sampling(crop_to_photo), n, n, Border::Replicate);
    input.iter_mut().for_each(|v| *v /= 255.0);
    let out = model.run(&[&input])?;
    // z is in crop pixels like x; scale it by the crop's size as x is.
    let z_scale = roi.size / n as f32;
    let mut vtx2xyz: Vec<[f32; 3]> = out[0]
        .chunks_exact(3)
        .map(|c| {
            let p = crop_to_photo.transform_point2(Vec2::new(c[0], c[1]));
            [p.x, p.y, c[2] * z_scale]
        })
        .collect();
    let irises = vtx2xyz.split_off(NUM_BASE_VERTICES);
    let presence = 1.0 / (1.0 + (-out[1][0]).exp());
    Ok(Landmarks {
        presence,
        vtx2xyz,
        irises,
    })
}

/// RGB values (0..255, `#H×#W×3`) of the `width×height` part of `img` from
/// `origin`, zero beyond it.
fn window_pixels(img: &RgbImage, origin: [usize; 2], width: usize, height: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; width * height * 3];
    let (iw, ih) = (img.width() as usize, img.height() as usize);
    let raw = img.as_raw();
    for y in 0..height.min(ih.saturating_sub(origin[1])) {
        let row = (origin[1] + y) * iw;
        let n = width.min(iw.saturating_sub(origin[0]));
        let src = &raw[(row + origin[0]) * 3..(row + origin[0] + n) * 3];
        out[y * width * 3..(y * width + n) * 3]
            .iter_mut()
            .zip(src)
            .for_each(|(o, &v)| *o = v as f32);
    }
    out
}

/// BlazeFace: `input` 1×H×W×3 RGB in [−1, 1] (sides multiples of 16; trained
/// at 128×128) → `regressors` 1×A×16, `classificators` 1×A×1 (logits), A
/// anchors ([`blazeface::anchors`]).
pub fn load_detector() -> Result<OnnxModel, OnnxError> {
    OnnxModel::load(
        "models/face_detection_short_range.onnx",
        DETECTOR_ONNX,
        &[TensorSpec {
            name: "input",
            shape: &[1, -1, -1, 3],
        }],
        &[
            TensorSpec {
                name: "regressors",
                shape: &[1, -1, 16],
            },
            TensorSpec {
                name: "classificators",
                shape: &[1, -1, 1],
            },
        ],
    )
}

/// The face mesh: `input_1` 1×192×192×3 RGB in [0, 1] → `conv2d_21`
/// 1×1×1×1404 (468 × xyz in crop pixels), `conv2d_31` 1×1×1×1 (presence logit).
pub fn load_mesh_model() -> Result<OnnxModel, OnnxError> {
    OnnxModel::load(
        "models/face_landmark.onnx",
        MESH_ONNX,
        &[TensorSpec {
            name: "input_1",
            shape: &[1, 192, 192, 3],
        }],
        &[
            TensorSpec {
                name: "conv2d_21",
                shape: &[1, 1, 1, 1404],
            },
            TensorSpec {
                name: "conv2d_31",
                shape: &[1, 1, 1, 1],
            },
        ],
    )
}

/// The two face models and the mesh topology, loaded once.
pub struct ShapeRec {
    detector: OnnxModel,
    mesh_model: OnnxModel,
    refit_model: OnnxModel,
    topology: Arc<FaceTopology>,
    options: ShapeRecOptions,
}

impl ShapeRec {
    pub fn new(options: ShapeRecOptions) -> Result<Self, ShapeRecError> {
        Ok(Self {
            detector: load_detector()?,
            mesh_model: load_mesh_model()?,
            refit_model: load_refit_model()?,
            topology: Arc::new(FaceTopology::bundled()?),
            options,
        })
    }

    pub fn topology(&self) -> &Arc<FaceTopology> {
        &self.topology
    }

    /// Every face in the photo, largest first.
    pub fn run(&mut self, photo: &RgbImage) -> Result<Vec<FaceFit>, ShapeRecError> {
        let mut fits = Vec::new();
        // Candidates are best first; beyond a few per face wanted, the rest
        // are clutter on a busy background.
        for det in self.detect(photo)?.into_iter().take(4 * self.options.max_faces) {
            let mut roi = FaceRoi::from_detection(
                det.bbox,
                Vec2::from(det.keypoints[blazeface::RIGHT_EYE]),
                Vec2::from(det.keypoints[blazeface::LEFT_EYE]),
            );
            let mut landmarks = self.landmarks(photo, &roi)?;
            if landmarks.presence < self.options.min_presence {
                continue;
            }
            if self.options.second_pass {
                roi = FaceRoi::from_landmarks(&landmarks.vtx2xyz);
                landmarks = self.refit(photo, &roi)?;
                if landmarks.presence < self.options.min_refit_presence {
                    continue;
                }
            }
            let Some(frame) = self.frame(&landmarks.vtx2xyz) else {
                continue;
            };
            // Two detections of one face give one fit: keep the better-scored.
            if fits
                .iter()
                .any(|f: &FaceFit| same_face(f, &landmarks, &frame, self.options.duplicate_distance))
            {
                continue;
            }
            let mesh = self.subdivide(&landmarks.vtx2xyz, &frame, photo.width(), photo.height());
            fits.push(FaceFit {
                detection: det,
                roi,
                landmarks,
                frame,
                mesh,
            });
        }
        fits.sort_by(|a, b| b.detection.area().total_cmp(&a.detection.area()));
        fits.truncate(self.options.max_faces);
        Ok(fits)
    }

    /// Face detections in photo pixels over the detection pyramid, best
    /// first: each level's after weighted suppression, coarse to fine, each
    /// finer level adding only the faces the coarser ones missed (a coarser
    /// level sees a face whole, with its context; the letterbox's detections
    /// are MediaPipe's own).
    pub fn detect(&mut self, photo: &RgbImage) -> Result<Vec<Detection>, ShapeRecError> {
        let plan = pyramid::plan(photo.width(), photo.height(), self.options.min_face_px);
        // Each level image once, downscaled with area averaging (bilinear
        // sampling at a tenth of the size would alias), each coarser level
        // from the finer one before it.
        let mut levels: Vec<Option<RgbImage>> = vec![None; plan.levels.len()];
        for l in (1..plan.levels.len()).rev() {
            let [w, h] = plan.levels[l];
            let source = levels.get(l + 1).and_then(Option::as_ref).unwrap_or(photo);
            levels[l] = Some(image::imageops::thumbnail(source, w as u32, h as u32));
        }
        let mut found: Vec<Detection> = Vec::new();
        let mut level_found = Vec::new();
        for (w, win) in plan.windows.iter().enumerate() {
            let mut input = match win.source {
                pyramid::Source::Letterbox => warp_affine(
                    photo,
                    sampling(win.input_to_photo),
                    win.width,
                    win.height,
                    Border::Constant([0.0; 3]),
                ),
                pyramid::Source::Level { level, origin } => {
                    let img = levels[level].as_ref().expect("level image");
                    window_pixels(img, origin, win.width, win.height)
                }
            };
            input.iter_mut().for_each(|v| *v = *v / 127.5 - 1.0);
            let out = self.detector.run_shaped(&[(&[1, win.height, win.width, 3], &input)])?;
            let anchors = blazeface::anchors(win.height, win.width);
            let to_photo = |p: [f32; 2]| win.input_to_photo.transform_point2(Vec2::from(p)).to_array();
            for d in blazeface::decode(&out[0], &out[1], &anchors, self.options.min_detection_score) {
                let (cx, cy) = ((d.bbox[0] + d.bbox[2]) / 2.0, (d.bbox[1] + d.bbox[3]) / 2.0);
                let [x0, y0, x1, y1] = win.keep;
                let owned = cx >= x0 && cx < x1 && cy >= y0 && cy < y1;
                if !owned || win.max_face.is_some_and(|m| d.bbox[2] - d.bbox[0] > m) {
                    continue;
                }
                let [bx0, by0] = to_photo([d.bbox[0], d.bbox[1]]);
                let [bx1, by1] = to_photo([d.bbox[2], d.bbox[3]]);
                level_found.push(Detection {
                    score: d.score,
                    bbox: [bx0, by0, bx1, by1],
                    keypoints: d.keypoints.map(to_photo),
                });
            }
            let level_ends = plan
                .windows
                .get(w + 1)
                .is_none_or(|next| level_of(next) != level_of(win));
            if level_ends {
                for d in blazeface::weighted_nms(std::mem::take(&mut level_found), self.options.nms_iou) {
                    if !found
                        .iter()
                        .any(|k| blazeface::overlapping(&k.bbox, &d.bbox, self.options.nms_iou))
                    {
                        found.push(d);
                    }
                }
            }
        }
        found.sort_by(|a, b| b.score.total_cmp(&a.score));
        Ok(found)
    }

    /// Runs the face-mesh model on the crop `roi` and maps its 468 vertices
    /// to photo pixels.
    pub fn landmarks(&mut self, photo: &RgbImage, roi: &FaceRoi) -> Result<Landmarks, ShapeRecError> {
        run_landmarks(&mut self.mesh_model, MESH_INPUT_SIZE, photo, roi)
    }

    /// Runs the Face Landmarker's model on the crop `roi` (best made from
    /// landmarks, [`FaceRoi::from_landmarks`]) and maps its 468 vertices and
    /// the irises to photo pixels.
    pub fn refit(&mut self, photo: &RgbImage, roi: &FaceRoi) -> Result<Landmarks, ShapeRecError> {
        run_landmarks(&mut self.refit_model, REFIT_INPUT_SIZE, photo, roi)
    }

    /// The canonical frame of 468 base vertices.
    pub fn frame(&self, vtx2xyz: &[[f32; 3]]) -> Option<FaceFrame> {
        let base = &self.topology.base;
        let midline: Vec<usize> = base.midline.concat();
        FaceFrame::fit(
            vtx2xyz,
            &self.topology.mirror,
            &midline,
            &base.curve(CurveName::RightEye).vertices,
            &base.curve(CurveName::LeftEye).vertices,
        )
    }

    /// The skirted, refined mesh of 468 base vertices with `frame`, in a
    /// `width×height` photo.
    pub fn subdivide(&self, vtx2xyz: &[[f32; 3]], frame: &FaceFrame, width: u32, height: u32) -> FaceMesh {
        debug_assert_eq!(vtx2xyz.len(), NUM_BASE_VERTICES);
        let mut fine = self.topology.subdivision.smooth.apply(vtx2xyz);
        // The ring: each silhouette vertex pushed outward in the face's own
        // plane, at its depth.
        let out = SKIRT_MM * frame.scale;
        let ring: Vec<[f32; 3]> = self
            .topology
            .skirt
            .ring2vtx
            .iter()
            .map(|&v| {
                let p = Vec3::from(fine[v]);
                let c = frame.rotation.transpose() * (p - frame.translation);
                let dir = Vec3::new(c.x, c.y, 0.0).normalize_or_zero();
                (p + frame.rotation * dir * out).to_array()
            })
            .collect();
        fine.extend(ring);
        let (w, h) = (width as f32, height as f32);
        let vtx2tex = fine.iter().map(|p| [p[0] / w, p[1] / h]).collect();
        FaceMesh { vtx2xyz: fine, vtx2tex }
    }
}
