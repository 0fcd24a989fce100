//! What `fit` and `edit` print and draw: the JSON shape of a fitted (or
//! exaggerated) face, overlays, and writing to stdout.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use caric_imaging::overlay::{draw_dot, draw_polyline};
use caric_imaging::{PhotoLimits, RgbImage, image};
use caric_stages::FaceTopology;
use caric_stages::expression::Blendshapes;
use caric_stages::shape_rec::FaceFit;
use caric_stages::sketch::{FeatureCurves, SideView, front_curves, side_curves};
use serde::Serialize;

/// What `fit` and `edit` write, beside what each computes.
#[derive(clap::Args)]
pub struct OutputArgs {
    /// Print the face(s) as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write the photo with the face's curves drawn over it (`edit`: the
    /// original ones in grey, the edited ones in green).
    #[arg(long, value_name = "OUT.png")]
    pub overlay: Option<PathBuf>,
    /// Write the side view's curves (profile and near-side features) on a
    /// blank canvas the size of the photo, in the side view's pixel frame
    /// (`edit`: before in grey, after in blue).
    #[arg(long, value_name = "OUT.png")]
    pub side: Option<PathBuf>,
    /// Refuse photos with more pixels than this.
    #[arg(long, default_value_t = PhotoLimits::default().max_pixels)]
    pub max_pixels: u64,
}

impl OutputArgs {
    pub fn limits(&self) -> PhotoLimits {
        PhotoLimits {
            max_pixels: self.max_pixels,
            ..PhotoLimits::default()
        }
    }
}

#[derive(Serialize)]
pub struct FitJson {
    pub image: ImageJson,
    pub faces: Vec<FaceJson>,
}

#[derive(Serialize)]
pub struct ImageJson {
    pub width: u32,
    pub height: u32,
}

#[derive(Serialize)]
pub struct FaceJson {
    /// Face-presence probability of the landmark model, in [0, 1].
    score: f32,
    /// The detector's own score, in [0, 1].
    detection_score: f32,
    /// Detector box `[x0, y0, x1, y1]`, photo pixels.
    #[serde(rename = "box")]
    bbox: [f32; 4],
    /// The 468 base vertices `[x, y, z]`, MediaPipe's order, photo pixels.
    landmarks: Vec<[f32; 3]>,
    /// The 10 iris points `[x, y, z]` of the photo's fit (the subject's right
    /// iris centre and 4 contour points, then the left's); empty when fitted
    /// in one pass.
    irises: Vec<[f32; 3]>,
    /// The face's expression: MediaPipe's blendshape scores (in [0, 1]) by
    /// their names, read from its landmarks (the photo's fit, or M_c for
    /// `carictl edit`); absent where they have no irises (fitted in one pass).
    #[serde(skip_serializing_if = "Option::is_none")]
    expression: Option<BTreeMap<&'static str, f32>>,
    /// M⁰, the neutral face: the 468 base vertices with that expression
    /// taken off through the expression rig, like `landmarks`; absent with
    /// `expression`.
    #[serde(skip_serializing_if = "Option::is_none")]
    neutral: Option<Vec<[f32; 3]>>,
    /// Frontal feature curves from the subdivided mesh, photo pixels.
    curves: BTreeMap<&'static str, Vec<[f32; 2]>>,
    /// Side-view curves, in the side view's pixel frame (see `caric_stages::sketch::curves`).
    side: BTreeMap<&'static str, Vec<[f32; 2]>>,
    /// `photo = scale · rotation · canonical_mm + translation`.
    frame: FrameJson,
}

#[derive(Serialize)]
struct FrameJson {
    /// Row-major 3×3; its columns are the face's x, y, z axes in the photo.
    rotation: [[f32; 3]; 3],
    scale_px_per_mm: f32,
    translation: [f32; 3],
}

fn round2(v: f32) -> f32 {
    (v * 100.0).round() / 100.0
}

fn curves_json(c: &FeatureCurves) -> BTreeMap<&'static str, Vec<[f32; 2]>> {
    c.curves
        .iter()
        .map(|(k, p)| (*k, p.points.iter().map(|q| q.map(round2)).collect()))
        .collect()
}

/// The face `f` with its mesh at `mesh: #V×3` (the fit's own, or M_c): the
/// landmarks are the mesh's first 468 vertices, the base mesh's.
pub fn face_json(
    topology: &FaceTopology,
    f: &FaceFit,
    mesh: &[[f32; 3]],
    expression: Option<(&Blendshapes, &[[f32; 3]])>,
) -> FaceJson {
    let base = topology.base.num_vertices();
    FaceJson {
        score: f.landmarks.presence,
        detection_score: f.detection.score,
        bbox: f.detection.bbox.map(round2),
        landmarks: mesh[..base].iter().map(|p| p.map(round2)).collect(),
        irises: f.landmarks.irises.iter().map(|p| p.map(round2)).collect(),
        expression: expression.map(|(e, _)| e.named().map(|(n, w)| (n, (w * 1e4).round() / 1e4)).collect()),
        neutral: expression.map(|(_, m0)| m0.iter().map(|p| p.map(round2)).collect()),
        curves: curves_json(&front_curves(&topology.refined, mesh)),
        side: curves_json(&side_curves(&topology.refined, &SideView { frame: f.frame }, mesh)),
        frame: FrameJson {
            rotation: f.frame.rotation.transpose().to_cols_array_2d(),
            scale_px_per_mm: f.frame.scale,
            translation: f.frame.translation.to_array(),
        },
    }
}

/// A pen that reads well at any face size.
fn pen_width(f: &FaceFit) -> f32 {
    let b = f.detection.bbox;
    ((b[2] - b[0]).max(b[3] - b[1]) / 180.0).max(1.5)
}

pub const GREEN: [u8; 3] = [0, 255, 90];
pub const GREY: [u8; 3] = [150, 150, 150];

/// Draws the front curves of `mesh` (and, with `dots`, its 468 landmarks and
/// the detector's box) over `canvas`.
pub fn draw_front(
    canvas: &mut RgbImage,
    topology: &FaceTopology,
    f: &FaceFit,
    mesh: &[[f32; 3]],
    color: [u8; 3],
    dots: bool,
) {
    let pen = pen_width(f);
    if dots {
        for p in &mesh[..topology.base.num_vertices()] {
            draw_dot(canvas, [p[0], p[1]], pen * 0.5, [255, 230, 0]);
        }
        let b = f.detection.bbox;
        draw_polyline(
            canvas,
            &[[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]],
            true,
            pen * 0.6,
            [0, 160, 255],
        );
    }
    for (_, curve) in &front_curves(&topology.refined, mesh).curves {
        draw_polyline(canvas, &curve.points, curve.closed, pen, color);
    }
}

/// Draws the side view's curves of `mesh` over `canvas`.
pub fn draw_side(canvas: &mut RgbImage, topology: &FaceTopology, f: &FaceFit, mesh: &[[f32; 3]], color: [u8; 3]) {
    let pen = pen_width(f);
    for (_, curve) in &side_curves(&topology.refined, &SideView { frame: f.frame }, mesh).curves {
        draw_polyline(canvas, &curve.points, curve.closed, pen, color);
    }
}

/// A blank canvas for the side view, the photo's size.
pub fn side_canvas(width: u32, height: u32) -> RgbImage {
    RgbImage::from_pixel(width, height, image::Rgb([245, 245, 245]))
}

pub fn save(canvas: &RgbImage, path: &Path) -> Result<(), String> {
    canvas
        .save(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Writes `text` to stdout; a reader that stops early (`| head`) is not an
/// error worth a panic.
pub fn print(text: &str) -> Result<(), String> {
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(format!("cannot write to stdout: {e}")),
        _ => Ok(()),
    }
}

pub fn to_json(out: &FitJson) -> Result<String, String> {
    serde_json::to_string(out).map(|s| s + "\n").map_err(|e| e.to_string())
}
