//! The pipeline work of a drawing session, run on blocking threads: opening
//! a photo (decode, shapeRec, the face's session), applying an edit, the
//! curves and preview after it, and the final synthesis. It computes only:
//! `live` puts it together with the journal.
//! Models are loaded once; shapeRec instances are pooled, since each holds
//! its own ONNX sessions and runs one photo at a time.

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use caric_imaging::image::{ImageEncoder, codecs::png::PngEncoder};
use caric_imaging::{PhotoLimits, Plane, decode_photo};
use caric_session::Stage;
use caric_stages::caric_infer::{CaricNet, CaricNetContext};
use caric_stages::detail_enhance::{self, DetailNet};
use caric_stages::expression::{BlendshapeNet, blendshapes};
use caric_stages::refinement::{EarOutlines, MouthFill, MouthTemplate, Refinement, check_outlines};
use caric_stages::session::{EditMark, Infer, Session, SessionEvent, StageTimings};
use caric_stages::sketch::{FeatureCurves, View};
use caric_stages::synthesis::{Progress, SynthesisStage};
use caric_stages::warping_3d::WarpField;
use caric_stages::{FaceChoice, FaceFit, FaceTopology, ShapeRec, ShapeRecError, ShapeRecOptions};

use crate::config::Config;
use crate::error::Refusal;
use crate::preview::{PreviewKind, PreviewRequest};

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("shapeRec: {0}")]
    ShapeRec(#[from] ShapeRecError),
    #[error("caricNet {path}: {message}")]
    CaricNet { path: PathBuf, message: String },
    #[error("average face: {0}")]
    AverageFace(String),
    #[error("detailNet {path}: {message}")]
    DetailNet { path: PathBuf, message: String },
    #[error("the blendshape model {path}: {message}")]
    Blendshapes { path: PathBuf, message: String },
}

/// A session's photo and face, as the client learns them on open.
#[derive(Debug, Clone)]
pub struct OpenedFace {
    pub width: u32,
    pub height: u32,
    /// Every face found: `[x_min, y_min, x_max, y_max]` and the detector's
    /// score.
    pub faces: Vec<([f32; 4], f32)>,
    /// The face the session is on, an index into `faces`.
    pub chosen: usize,
    /// What shapeRec took on the photo.
    pub shape_rec_ms: f64,
}

/// What a session's edits have set that its curves do not show.
#[derive(Debug, Clone, PartialEq)]
pub struct Choices {
    /// The view strokes go to.
    pub view: View,
    /// The mouth fill's id ([`MouthFill::id`]: a template's, `"auto"`, or
    /// empty for none).
    pub mouth: String,
    pub ear: Option<EarOutlines>,
}

/// A drawing session's edits at one moment ([`DrawSession::mark`]).
pub struct DrawMark {
    session: EditMark,
    refinement: Refinement,
}

impl DrawSession {
    /// Its edits as they are now, to be rewound to before the next
    /// exaggeration (a batch whose journal failed).
    pub fn mark(&self) -> DrawMark {
        DrawMark {
            session: self.session.mark(),
            refinement: self.refinement.clone(),
        }
    }

    pub fn rewind(&mut self, mark: DrawMark) -> Result<(), Refusal> {
        self.refinement = mark.refinement;
        Ok(self.session.rewind(mark.session)?)
    }

    /// Previews as `preview` asks from now on, if given.
    pub fn set_preview(&mut self, preview: Option<PreviewRequest>) -> Result<(), Refusal> {
        self.preview = checked_preview(preview, self.photo.width as u32, self.photo.height as u32)?;
        Ok(())
    }

    /// The face mesh, if the client asked for it.
    pub fn face_mesh(&self) -> Option<FaceMesh> {
        self.preview.filter(|p| p.mesh)?;
        let s = &self.session;
        let n = s.topology().refined.num_vertices();
        let frame = s.fit().frame;
        Some(FaceMesh {
            triangles: s
                .topology()
                .refined
                .tri2vtx
                .iter()
                .flatten()
                .map(|&v| v as u32)
                .collect(),
            photo_xyz: s.fit().mesh.vtx2xyz[..n].iter().flatten().copied().collect(),
            axes: frame.rotation.to_cols_array(),
            centre: frame.translation.to_array(),
            px_per_mm: frame.scale,
        })
    }

    pub fn choices(&self) -> Choices {
        Choices {
            view: self.session.view(),
            mouth: self.refinement.mouth.id().to_string(),
            ear: self.refinement.ear.clone(),
        }
    }
}

/// M_c's curves in both views after an event, the preview, and what they
/// took.
pub struct Update {
    pub front: FeatureCurves,
    pub side: FeatureCurves,
    pub timings: StageTimings,
    /// What the client asked its previews as (empty when it asked for
    /// none), and what it took (`None` then).
    pub preview: Preview,
    /// M_c's vertices of [`FaceMesh`] (three floats a vertex, photo px),
    /// when the client asked for the mesh.
    pub mesh_xyz: Option<Vec<f32>>,
    /// The synthesis will fill M_c's mouth (its refinement's template
    /// applies to it as it is now).
    pub mouth_filled: bool,
    pub preview_ms: Option<f64>,
    /// Syncing the edits to the journal, for an edit's answer.
    pub journal_ms: Option<f64>,
}

impl Update {
    /// Each stage's time.
    pub fn stage_timings(&self) -> Vec<(Stage, f64)> {
        let t = &self.timings;
        [
            (Stage::Sketch, t.sketch_ms),
            (Stage::CaricInfer, t.caric_infer_ms),
            (Stage::CaricRecon, t.caric_recon_ms),
            (Stage::Expression, t.expression_ms),
        ]
        .into_iter()
        .chain(self.preview_ms.map(|ms| (Stage::Preview, ms)))
        .chain(self.journal_ms.map(|ms| (Stage::Journal, ms)))
        .collect()
    }
}

/// The face mesh a client that draws the 3D face gets once a session: the
/// refined mesh (without its anchor ring), M on the photo, and the frame.
pub struct FaceMesh {
    /// `#F×3` vertex indices.
    pub triangles: Vec<u32>,
    /// M, `#V×3` photo px.
    pub photo_xyz: Vec<f32>,
    /// The frame's axes, column by column, its centre, and its photo px
    /// per mm.
    pub axes: [f32; 9],
    pub centre: [f32; 3],
    pub px_per_mm: f32,
}

/// A preview as its client asked for it.
pub enum Preview {
    None,
    /// At the size asked for.
    Jpeg(Vec<u8>),
    /// For the client to draw (`PreviewKind::WarpField`).
    Field(Box<WarpField>),
}

/// An edit of a drawing session: of its sketches, or of the refinements
/// (§6.2) its synthesis applies.
#[derive(Debug, Clone)]
pub enum DrawEdit {
    Sketch(SessionEvent),
    /// The mouth fill's id: a bundled template's, `"auto"`, or empty for
    /// none.
    Mouth(String),
    /// An ear's outlines; `None` for no ear edit.
    Ear(Option<EarOutlines>),
    /// The previews' size and region from now on (`None`: no previews);
    /// their kind and the mesh are kept. Not a session edit: not journalled.
    Preview(Option<PreviewRequest>),
}

/// A drawing session with the photo its previews are warped from.
pub struct DrawSession {
    pub session: Session,
    photo: Plane<[f32; 3]>,
    refinement: Refinement,
    /// What the client wants its previews as, if it wants them.
    preview: Option<PreviewRequest>,
}

/// What a session on a photo of `pixels` holds at its peak (its synthesis
/// running), bytes: above every peak measured from 0.65 to 24 MP
/// (BENCHMARKS.md, "caricd's memory per session": 123 MiB at 0.65 MP,
/// 1,081 at 12, 1,956 at 24; this gives 220, 1,259 and 2,357).
pub fn session_bytes(pixels: u64) -> u64 {
    SESSION_BASE_BYTES + SESSION_BYTES_PER_PIXEL * pixels
}

const SESSION_BASE_BYTES: u64 = 160 << 20;
const SESSION_BYTES_PER_PIXEL: u64 = 96;

/// The largest preview side and size served: a display, not a print (a
/// client zoomed in asks for the part it shows, `PreviewRequest::region`).
pub const MAX_PREVIEW_SIDE: u32 = 4096;
pub const MAX_PREVIEW_PIXELS: u64 = 1 << 20;
/// JPEG quality of the previews.
const PREVIEW_QUALITY: u8 = 85;

/// What one session may hold, across its streams and the daemon's
/// restarts (its journal counts).
#[derive(Debug, Clone, Copy)]
pub struct SessionLimits {
    pub max_edits: u64,
    pub max_journal_bytes: u64,
}

pub struct Pipeline {
    limits: PhotoLimits,
    session_limits: SessionLimits,
    topology: Arc<FaceTopology>,
    shape_recs: ShapeRecPool,
    /// caricNet's model and what its sessions share; `None` for naiveDeform.
    caricnet: Option<(PathBuf, Arc<CaricNetContext>)>,
    detailnet: DetailNet,
    /// Reads the photo's expression, which each session takes off its face.
    blendshapes: BlendshapeNet,
    mouths: Vec<Arc<MouthTemplate>>,
}

impl Pipeline {
    /// Loads the models (checking caricNet's loads), so a bad model fails
    /// the daemon's start rather than its first session.
    pub fn load(config: &Config) -> Result<Self, PipelineError> {
        let shape_rec = ShapeRec::new(ShapeRecOptions::default())?;
        let topology = shape_rec.topology().clone();
        let caricnet = if config.naive {
            None
        } else {
            load_caricnet(&config.caricnet)?;
            let context = CaricNetContext::bundled(&topology).map_err(PipelineError::AverageFace)?;
            Some((config.caricnet.clone(), Arc::new(context)))
        };
        let path = detail_enhance::default_path();
        let detailnet = DetailNet::load(&path).map_err(|e| PipelineError::DetailNet {
            path,
            message: e.to_string(),
        })?;
        let path = blendshapes::default_path();
        let blendshapes = BlendshapeNet::load(&path).map_err(|e| PipelineError::Blendshapes {
            path,
            message: e.to_string(),
        })?;
        let limits = PhotoLimits {
            max_pixels: config.max_photo_pixels,
            ..PhotoLimits::default()
        };
        let mouths = MouthTemplate::bundled().into_iter().map(Arc::new).collect();
        let session_limits = SessionLimits {
            max_edits: config.max_edits_per_session,
            max_journal_bytes: config.max_journal_mib << 20,
        };
        Ok(Self {
            limits,
            session_limits,
            topology,
            shape_recs: ShapeRecPool::new(shape_rec),
            caricnet,
            detailnet,
            blendshapes,
            mouths,
        })
    }

    /// Decodes `photo` (an encoded image), fits its faces and opens a
    /// session on the face `face` names, its curves drawn; previews as
    /// `preview` asks after every event, if given.
    pub fn open(
        &self,
        photo: &[u8],
        face: &FaceChoice,
        preview: Option<PreviewRequest>,
    ) -> Result<(Box<DrawSession>, OpenedFace, Update), Refusal> {
        // The size first, before the photo is decoded; the region once its size is known.
        checked_preview(
            preview.map(|p| PreviewRequest { region: None, ..p }),
            u32::MAX,
            u32::MAX,
        )?;
        let image = decode_photo(photo, self.limits)?;
        let preview = checked_preview(preview, image.width(), image.height())?;
        let (fits, shape_rec_ms) = self.shape_recs.run(&image)?;
        let faces = fits.iter().map(|f| (f.detection.bbox, f.detection.score)).collect();
        let infer = match &self.caricnet {
            None => Infer::Naive,
            Some((path, context)) => Infer::CaricNet(
                load_caricnet(path).map_err(|e| Refusal::Internal(e.to_string()))?,
                context.clone(),
            ),
        };
        let (session, chosen) = Session::on_face(
            self.topology.clone(),
            fits,
            face,
            image.width(),
            image.height(),
            infer,
            Some(&self.blendshapes),
        )?;
        let opened = OpenedFace {
            width: image.width(),
            height: image.height(),
            faces,
            chosen,
            shape_rec_ms,
        };
        let mut draw = Box::new(DrawSession {
            session,
            photo: Plane::from_rgb(&image),
            refinement: Refinement::default(),
            preview,
        });
        let update = encode_update(&mut draw)?;
        Ok((draw, opened, update))
    }
}

/// What an accepted edit of a batch is answered with.
pub enum Applied {
    /// The batch's newest accepted edit: M_c after it.
    Updated(Update),
    /// An older one: applied, but not exaggerated on its own.
    Superseded,
}

impl Pipeline {
    /// Applies one edit, without exaggerating; a refused one changes
    /// nothing.
    pub fn edit(&self, draw: &mut DrawSession, edit: &DrawEdit) -> Result<(), Refusal> {
        match edit {
            DrawEdit::Sketch(event) => draw.session.edit(event)?,
            DrawEdit::Mouth(id) => {
                draw.refinement.mouth =
                    MouthFill::choose(id, &self.mouths).map_err(|e| Refusal::BadEvent(e.to_string()))?;
            }
            DrawEdit::Ear(None) => draw.refinement.ear = None,
            DrawEdit::Ear(Some(ear)) => {
                // Checked now, so that a bad outline is refused here and
                // not at the synthesis (which warps; this does not).
                check_outlines(&ear.traced, &ear.redrawn, draw.photo.width, draw.photo.height)
                    .map_err(|e| Refusal::BadEvent(format!("ear edit: {e}")))?;
                draw.refinement.ear = Some(ear.clone());
            }
            DrawEdit::Preview(asked) => {
                let kept = draw.preview;
                draw.set_preview(asked.map(|p| PreviewRequest {
                    kind: kept.map_or(p.kind, |k| k.kind),
                    mesh: kept.is_some_and(|k| k.mesh),
                    ..p
                }))?;
            }
        }
        Ok(())
    }

    /// What one session may hold.
    pub fn session_limits(&self) -> SessionLimits {
        self.session_limits
    }

    /// `photo` as the journal keeps it: without the metadata a camera
    /// writes (GPS, time, device), its orientation kept.
    pub fn kept_photo(&self, photo: &[u8]) -> Result<Vec<u8>, Refusal> {
        Ok(caric_imaging::without_metadata(photo, self.limits)?)
    }

    /// The photo's size, if it decodes within the limits.
    pub fn check_photo(&self, photo: &[u8]) -> Result<(u32, u32), Refusal> {
        Ok(decode_photo(photo, self.limits)?.dimensions())
    }
}

/// The session's curves and a preview at `preview` (its new client's
/// size), for a client resuming it.
pub fn resume(draw: &mut DrawSession, preview: Option<PreviewRequest>) -> Result<Update, Refusal> {
    draw.set_preview(preview)?;
    encode_update(draw)
}

/// shapeRec instances, each with its own ONNX sessions and one photo at a
/// time: at most one a core, since more would only share the cores, and
/// would hold their memory (tens of MB each) after a burst of opens.
struct ShapeRecPool {
    /// The idle instances, and how many there are in all.
    idle: Mutex<(Vec<ShapeRec>, usize)>,
    returned: Condvar,
    max: usize,
}

impl ShapeRecPool {
    fn new(first: ShapeRec) -> Self {
        let max = std::thread::available_parallelism().map_or(2, |n| n.get());
        Self {
            idle: Mutex::new((vec![first], 1)),
            returned: Condvar::new(),
            max,
        }
    }

    /// The faces of `image`, and what shapeRec took (not the wait for an
    /// instance).
    fn run(&self, image: &caric_imaging::RgbImage) -> Result<(Vec<FaceFit>, f64), Refusal> {
        let mut lease = self.lease()?;
        let t = Instant::now();
        let fits = lease.0.as_mut().expect("leased").1.run(image)?;
        Ok((fits, t.elapsed().as_secs_f64() * 1e3))
    }

    /// An idle instance, a new one if fewer than `max` exist, or the next
    /// one returned.
    fn lease(&self) -> Result<Lease<'_>, Refusal> {
        let poisoned = || Refusal::Internal("the shapeRec pool is poisoned".into());
        let mut idle = self.idle.lock().map_err(|_| poisoned())?;
        loop {
            if let Some(s) = idle.0.pop() {
                return Ok(Lease(Some((self, s))));
            }
            if idle.1 < self.max {
                idle.1 += 1;
                drop(idle);
                return match ShapeRec::new(ShapeRecOptions::default()) {
                    Ok(s) => Ok(Lease(Some((self, s)))),
                    Err(e) => {
                        self.forget();
                        Err(e.into())
                    }
                };
            }
            idle = self.returned.wait(idle).map_err(|_| poisoned())?;
        }
    }

    /// One instance fewer (lost to a failure): another may be made.
    fn forget(&self) {
        if let Ok(mut idle) = self.idle.lock() {
            idle.1 -= 1;
        }
        self.returned.notify_one();
    }
}

/// A shapeRec instance out of its pool: back when dropped, or, after a
/// panic, forgotten so that another can be made.
struct Lease<'a>(Option<(&'a ShapeRecPool, ShapeRec)>);

impl Drop for Lease<'_> {
    fn drop(&mut self) {
        let Some((pool, shape_rec)) = self.0.take() else { return };
        if std::thread::panicking() {
            pool.forget();
        } else if let Ok(mut idle) = pool.idle.lock() {
            idle.0.push(shape_rec);
            pool.returned.notify_one();
        }
    }
}

/// The final synthesis of a session, encoded.
pub struct Synthesized {
    pub picture: Vec<u8>,
    pub width: u32,
    pub height: u32,
    /// M_c as OBJ text, if asked for.
    pub mesh: Option<String>,
    /// What each stage took, then encoding the picture (and the mesh).
    pub timings: Vec<(Stage, Duration)>,
}

/// Picture formats a synthesis is sent in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PictureFormat {
    Png,
    Jpeg,
}

/// JPEG quality of synthesized pictures: for keeping, not previewing.
const PICTURE_QUALITY: u8 = 95;

impl Pipeline {
    /// Synthesizes the session's caricature photo, refines it, telling
    /// `progress` of each stage (it may cancel the rest), then encodes it
    /// if it is still `wanted`.
    pub fn synthesize(
        &self,
        draw: &mut DrawSession,
        format: PictureFormat,
        mesh: bool,
        mut progress: impl FnMut(Stage, Duration) -> ControlFlow<()>,
        wanted: impl Fn() -> bool,
    ) -> Result<Synthesized, Refusal> {
        let mut timings: Vec<_> = draw
            .session
            .synthesize(&draw.photo, &self.detailnet, Named(&mut progress))?
            .timings
            .iter()
            .map(|&(stage, d)| (stage.into(), d))
            .collect();
        // The session keeps it: borrowed again, beside the session's fit and M_c.
        let synthesis = draw
            .session
            .last_synthesis()
            .ok_or_else(|| Refusal::Internal("the synthesis was not kept".into()))?;
        let cancelled = || Err(Refusal::Internal("cancelled: its client left".into()));
        let t = Instant::now();
        let refined = draw
            .refinement
            .apply(
                &synthesis.result,
                draw.session.topology(),
                &draw.session.fit().mesh.vtx2xyz,
                draw.session.mesh(),
            )
            .map_err(|e| Refusal::Internal(format!("refinement: {e}")))?;
        if refined.is_some() {
            timings.push((Stage::Refinement, t.elapsed()));
            if progress(Stage::Refinement, t.elapsed()).is_break() {
                return cancelled();
            }
        }
        // A picture nobody waits for is not encoded (an unchanged M_c's
        // synthesis is the last one, with no stage to report).
        if !wanted() {
            return cancelled();
        }
        let result = refined.as_ref().unwrap_or(&synthesis.result).to_rgb();
        let t = Instant::now();
        let (width, height) = result.dimensions();
        let mut picture = Vec::new();
        let encoded = match format {
            PictureFormat::Png => PngEncoder::new(&mut picture)
                .write_image(&result, width, height, caric_imaging::image::ExtendedColorType::Rgb8)
                .map_err(|e| e.to_string()),
            PictureFormat::Jpeg => jpeg(&mut picture, &result, PICTURE_QUALITY),
        };
        encoded.map_err(|e| Refusal::Internal(format!("encoding the picture: {e}")))?;
        let topology = draw.session.topology();
        let mesh = mesh.then(|| {
            caric_geometry::obj(
                draw.session.mesh(),
                &topology.skirted_vtx2uv(),
                &topology.skirted_tri2vtx(),
            )
        });
        timings.push((Stage::Encode, t.elapsed()));
        Ok(Synthesized {
            picture,
            width,
            height,
            mesh,
            timings,
        })
    }
}

/// Synthesis stages to `progress` as [`Stage`]s.
struct Named<'a, F>(&'a mut F);

impl<F: FnMut(Stage, Duration) -> ControlFlow<()>> Progress for Named<'_, F> {
    fn stage_done(&mut self, stage: SynthesisStage, took: Duration) -> ControlFlow<()> {
        (self.0)(stage.into(), took)
    }
}

/// `image` as JPEG at `quality`, by jpeg-encoder: 2.7× faster than the
/// `image` crate's encoder on previews (`cargo bench -p caricd --bench
/// preview`, BENCHMARKS.md).
fn jpeg(out: &mut Vec<u8>, image: &caric_imaging::RgbImage, quality: u8) -> Result<(), String> {
    let (w, h) = image.dimensions();
    let side = |s: u32| u16::try_from(s).map_err(|_| format!("{w}×{h} is over JPEG's 65,535 pixels a side"));
    jpeg_encoder::Encoder::new(out, quality)
        .encode(image.as_raw(), side(w)?, side(h)?, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| e.to_string())
}

/// `preview` if its size is one served and its region lies in the
/// `width × height` photo.
fn checked_preview(
    preview: Option<PreviewRequest>,
    width: u32,
    height: u32,
) -> Result<Option<PreviewRequest>, Refusal> {
    let Some(p) = preview else { return Ok(None) };
    let (w, h) = (p.width, p.height);
    if w == 0
        || h == 0
        || w > MAX_PREVIEW_SIDE
        || h > MAX_PREVIEW_SIDE
        || u64::from(w) * u64::from(h) > MAX_PREVIEW_PIXELS
    {
        return Err(Refusal::BadEvent(format!(
            "preview size {w}×{h}: each side must be 1 to {MAX_PREVIEW_SIDE}, and at most {MAX_PREVIEW_PIXELS} pixels"
        )));
    }
    if let Some(r @ [x0, y0, x1, y1]) = p.region
        && !(x0 >= 0.0 && y0 >= 0.0 && x1 <= width as f32 && y1 <= height as f32)
    {
        return Err(Refusal::BadEvent(format!(
            "preview region {r:?} must lie in the {width}×{height} photo"
        )));
    }
    Ok(Some(p))
}

/// The session's answer to an edit as it is now: its curves and, if its
/// client asked for them, a preview frame warped and encoded as JPEG, or the
/// warp for the client to draw.
pub fn encode_update(draw: &mut DrawSession) -> Result<Update, Refusal> {
    let t = Instant::now();
    let preview = match draw.preview {
        None => Preview::None,
        Some(PreviewRequest {
            kind: PreviewKind::WarpField,
            ..
        }) => Preview::Field(Box::new(draw.session.preview_field(&draw.photo)?)),
        Some(PreviewRequest {
            width, height, region, ..
        }) => {
            let frame = draw
                .session
                .preview(&draw.photo, width as usize, height as usize, region)?
                .to_rgb();
            let mut bytes = Vec::new();
            jpeg(&mut bytes, &frame, PREVIEW_QUALITY).map_err(|e| Refusal::Internal(format!("preview JPEG: {e}")))?;
            Preview::Jpeg(bytes)
        }
    };
    let s = &draw.session;
    let n = s.topology().refined.num_vertices();
    let mesh_xyz = draw
        .preview
        .filter(|p| p.mesh)
        .map(|_| s.mesh()[..n].iter().flatten().copied().collect());
    let mouth_filled = draw
        .refinement
        .mouth_template(s.topology(), &s.fit().mesh.vtx2xyz, s.mesh(), draw.photo.size())
        .is_some();
    Ok(Update {
        front: s.curves(View::Front),
        side: s.curves(View::Side),
        timings: s.timings(),
        preview,
        mesh_xyz,
        mouth_filled,
        preview_ms: draw.preview.map(|_| t.elapsed().as_secs_f64() * 1e3),
        journal_ms: None,
    })
}

fn load_caricnet(path: &std::path::Path) -> Result<CaricNet, PipelineError> {
    CaricNet::load(path).map_err(|e| PipelineError::CaricNet {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
