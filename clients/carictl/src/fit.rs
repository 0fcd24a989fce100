//! `carictl fit PHOTO [--json] [--overlay OUT.png]`: shapeRec and the sketch
//! curves on one photo, without a daemon.
//!
//! Exit codes: 0 with at least one face, 2 when no face is found, 1 on any
//! error (unreadable or unsupported photo, over the pixel limit, models).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use caric_imaging::overlay::{draw_dot, draw_polyline};
use caric_imaging::{PhotoLimits, RgbImage, image, read_photo};
use caric_stages::shape_rec::FaceFit;
use caric_stages::sketch::{FeatureCurves, SideView, front_curves, side_curves};
use caric_stages::{FaceTopology, ShapeRec, ShapeRecOptions};
use serde::Serialize;

#[derive(clap::Args)]
pub struct FitArgs {
    /// The photo (PNG, JPEG, TIFF, WebP or BMP).
    photo: PathBuf,
    /// Print the fit as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Write the photo with the fitted curves drawn over it.
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// Write the side view's curves (profile and near-side features) on a
    /// blank canvas the size of the photo, in the side view's pixel frame.
    #[arg(long, value_name = "OUT.png")]
    side: Option<PathBuf>,
    /// Refuse photos with more pixels than this.
    #[arg(long, default_value_t = PhotoLimits::default().max_pixels)]
    max_pixels: u64,
}

#[derive(Serialize)]
struct FitJson {
    image: ImageJson,
    faces: Vec<FaceJson>,
}

#[derive(Serialize)]
struct ImageJson {
    width: u32,
    height: u32,
}

#[derive(Serialize)]
struct FaceJson {
    /// Face-presence probability of the landmark model, in [0, 1].
    score: f32,
    /// The detector's own score, in [0, 1].
    detection_score: f32,
    /// Detector box `[x0, y0, x1, y1]`, photo pixels.
    #[serde(rename = "box")]
    bbox: [f32; 4],
    /// The 468 base vertices `[x, y, z]`, MediaPipe's order, photo pixels.
    landmarks: Vec<[f32; 3]>,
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

pub fn run(args: &FitArgs) -> ExitCode {
    match fit(args) {
        Ok(0) => {
            eprintln!("carictl: no face found in {}", args.photo.display());
            ExitCode::from(2)
        }
        Ok(_) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("carictl: {}: {msg}", args.photo.display());
            ExitCode::from(1)
        }
    }
}

/// Fits the photo, prints and draws; returns the number of faces.
fn fit(args: &FitArgs) -> Result<usize, String> {
    let limits = PhotoLimits { max_pixels: args.max_pixels, ..PhotoLimits::default() };
    let photo = read_photo(&args.photo, limits).map_err(|e| e.to_string())?;
    let mut shape_rec = ShapeRec::new(ShapeRecOptions::default()).map_err(|e| e.to_string())?;
    let fits = shape_rec.run(&photo).map_err(|e| e.to_string())?;
    let topology = shape_rec.topology().clone();
    let text = if args.json {
        let out = FitJson {
            image: ImageJson { width: photo.width(), height: photo.height() },
            faces: fits.iter().map(|f| face_json(&topology, f)).collect(),
        };
        serde_json::to_string(&out).map_err(|e| e.to_string())? + "\n"
    } else {
        let mut t = format!("{}: {}×{}, {} face(s)\n", args.photo.display(), photo.width(), photo.height(), fits.len());
        for (i, f) in fits.iter().enumerate() {
            let b = f.detection.bbox;
            t += &format!(
                "  face {i}: presence {:.3}, box [{:.0}, {:.0}, {:.0}, {:.0}], {:.2} px/mm\n",
                f.landmarks.presence, b[0], b[1], b[2], b[3], f.frame.scale
            );
        }
        t
    };
    // A reader that stops early (`| head`) is not an error worth a panic.
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => return Err(format!("cannot write to stdout: {e}")),
        _ => {}
    }
    if let Some(path) = &args.overlay {
        let mut canvas = photo.clone();
        for f in &fits {
            draw_overlay(&mut canvas, &topology, f);
        }
        canvas.save(path).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if let Some(path) = &args.side {
        let mut canvas = RgbImage::from_pixel(photo.width(), photo.height(), image::Rgb([245, 245, 245]));
        for f in &fits {
            let pen = pen_width(f);
            for (_, curve) in &side_curves(&topology.refined, &SideView { frame: f.frame }, &f.mesh.vtx2xyz).curves {
                draw_polyline(&mut canvas, &curve.points, curve.closed, pen, [20, 60, 200]);
            }
        }
        canvas.save(path).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    Ok(fits.len())
}

fn round2(v: f32) -> f32 {
    (v * 100.0).round() / 100.0
}

fn curves_json(c: &FeatureCurves) -> BTreeMap<&'static str, Vec<[f32; 2]>> {
    c.curves.iter().map(|(k, p)| (*k, p.points.iter().map(|q| q.map(round2)).collect())).collect()
}

fn face_json(topology: &FaceTopology, f: &FaceFit) -> FaceJson {
    let r = f.frame.rotation.transpose().to_cols_array_2d();
    FaceJson {
        score: f.landmarks.presence,
        detection_score: f.detection.score,
        bbox: f.detection.bbox.map(round2),
        landmarks: f.landmarks.vtx2xyz.iter().map(|p| p.map(round2)).collect(),
        curves: curves_json(&front_curves(&topology.refined, &f.mesh.vtx2xyz)),
        side: curves_json(&side_curves(&topology.refined, &SideView { frame: f.frame }, &f.mesh.vtx2xyz)),
        frame: FrameJson { rotation: r, scale_px_per_mm: f.frame.scale, translation: f.frame.translation.to_array() },
    }
}

/// A pen that reads well at any face size.
fn pen_width(f: &FaceFit) -> f32 {
    let b = f.detection.bbox;
    ((b[2] - b[0]).max(b[3] - b[1]) / 180.0).max(1.5)
}

fn draw_overlay(canvas: &mut RgbImage, topology: &FaceTopology, f: &FaceFit) {
    let b = f.detection.bbox;
    let pen = pen_width(f);
    for p in &f.landmarks.vtx2xyz {
        draw_dot(canvas, [p[0], p[1]], pen * 0.5, [255, 230, 0]);
    }
    let box_pts = [[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]];
    draw_polyline(canvas, &box_pts, true, pen * 0.6, [0, 160, 255]);
    for (_, curve) in &front_curves(&topology.refined, &f.mesh.vtx2xyz).curves {
        draw_polyline(canvas, &curve.points, curve.closed, pen, [0, 255, 90]);
    }
}
