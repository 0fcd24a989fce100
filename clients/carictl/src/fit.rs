//! `carictl fit PHOTO [--json] [--overlay OUT.png] [--side OUT.png]
//! [--min-face PX] [--single-pass]`: shapeRec and the sketch curves on one
//! photo, without a daemon.
//!
//! Exit codes: 0 with at least one face, 2 when no face is found, 1 on any
//! error (unreadable or unsupported photo, over the pixel limit, models).

use std::path::PathBuf;
use std::process::ExitCode;

use caric_imaging::read_photo;
use caric_stages::expression::{BlendshapeNet, Blendshapes, blendshapes, neutral_of_fit};
use caric_stages::{ShapeRec, ShapeRecOptions};

use crate::report::{self, FitJson, GREEN, ImageJson, OutputArgs};

#[derive(clap::Args)]
pub struct FitArgs {
    /// The photo (PNG, JPEG, TIFF, WebP or BMP).
    photo: PathBuf,
    #[command(flatten)]
    out: OutputArgs,
    /// Narrowest face to look for, in photo pixels (smaller is slower).
    #[arg(long, value_name = "PX", default_value_t = ShapeRecOptions::default().min_face_px)]
    min_face: f32,
    /// Fit each face once from its detection, as MediaPipe's static-image
    /// pipeline does, without the refit from the first landmarks (and so
    /// without irises or the expression read from them).
    #[arg(long)]
    single_pass: bool,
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
    let photo = read_photo(&args.photo, args.out.limits()).map_err(|e| e.to_string())?;
    if !(args.min_face.is_finite() && args.min_face >= 1.0) {
        return Err(format!("--min-face {} is not a width of at least 1 px", args.min_face));
    }
    let options = ShapeRecOptions {
        min_face_px: args.min_face,
        second_pass: !args.single_pass,
        ..ShapeRecOptions::default()
    };
    let mut shape_rec = ShapeRec::new(options).map_err(|e| e.to_string())?;
    let fits = shape_rec.run(&photo).map_err(|e| e.to_string())?;
    let topology = shape_rec.topology().clone();
    let text = if args.out.json {
        // The expression needs the refit's irises: a single pass has none.
        let expression: Vec<Option<(Blendshapes, Vec<[f32; 3]>)>> = if args.single_pass {
            vec![None; fits.len()]
        } else {
            let net = BlendshapeNet::load(&blendshapes::default_path()).map_err(|e| e.to_string())?;
            fits.iter()
                .map(|f| neutral_of_fit(&topology, f, &net).map(|(m0, px)| Some((m0.photo, px))))
                .collect::<Result<_, _>>()
                .map_err(|e| e.to_string())?
        };
        let out = FitJson {
            image: ImageJson {
                width: photo.width(),
                height: photo.height(),
            },
            faces: fits
                .iter()
                .zip(&expression)
                .map(|(f, e)| report::face_json(&topology, f, &f.mesh.vtx2xyz, e.as_ref().map(|(b, px)| (b, &px[..]))))
                .collect(),
        };
        report::to_json(&out)?
    } else {
        let mut t = format!(
            "{}: {}×{}, {} face(s)\n",
            args.photo.display(),
            photo.width(),
            photo.height(),
            fits.len()
        );
        for (i, f) in fits.iter().enumerate() {
            let b = f.detection.bbox;
            t += &format!(
                "  face {i}: presence {:.3}, box [{:.0}, {:.0}, {:.0}, {:.0}], {:.2} px/mm\n",
                f.landmarks.presence, b[0], b[1], b[2], b[3], f.frame.scale
            );
        }
        t
    };
    report::print(&text)?;
    if let Some(path) = &args.out.overlay {
        let mut canvas = photo.clone();
        for f in &fits {
            report::draw_front(&mut canvas, &topology, f, &f.mesh.vtx2xyz, GREEN, true);
        }
        report::save(&canvas, path)?;
    }
    if let Some(path) = &args.out.side {
        let mut canvas = report::side_canvas(photo.width(), photo.height());
        for f in &fits {
            report::draw_side(&mut canvas, &topology, f, &f.mesh.vtx2xyz, [20, 60, 200]);
        }
        report::save(&canvas, path)?;
    }
    Ok(fits.len())
}
