//! The average face: the mean, in the canonical frame
//! (rotation removed, centred, 63 mm between the eye centres), of every face
//! fitted in the given photos, neutral (its expression taken off), and of
//! each one's mirror image, on the 468-vertex base mesh.

use std::path::PathBuf;

use caric_stages::average_face::{AverageFaceFile, AverageFaceSource, FORMAT};
use caric_stages::{ShapeRec, ShapeRecOptions};
use glam::Vec3;

use crate::neutral_faces::neutral_faces;

#[derive(clap::Args)]
pub struct Args {
    /// Portrait photos; every face found in each is used.
    #[arg(required = true)]
    photos: Vec<PathBuf>,
    /// Where to write the JSON file.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> Result<(), String> {
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).map_err(|e| e.to_string())?;
    let mirror = sr.topology().mirror.clone();
    let mut sum = vec![Vec3::ZERO; mirror.len()];
    let mut count = 0usize;
    let mut sources = Vec::new();
    for photo in neutral_faces(&mut sr, &args.photos)? {
        for f in &photo.faces {
            let canon: Vec<Vec3> = f.vtx2xyz.iter().map(|&p| f.frame.to_canonical(Vec3::from(p))).collect();
            for (i, s) in sum.iter_mut().enumerate() {
                // The face and its mirror image: vertex i of the mirror is
                // vertex mirror[i] reflected across x = 0.
                let m = canon[mirror[i]];
                *s += canon[i] + Vec3::new(-m.x, m.y, m.z);
            }
            count += 2;
        }
        sources.push(AverageFaceSource {
            file: photo.file,
            sha256: photo.sha256,
            faces: photo.faces.len(),
        });
    }
    if count == 0 {
        return Err("no face found in any photo".into());
    }
    let vertices = sum
        .iter()
        .map(|s| (*s / count as f32).to_array().map(|v| (v * 1000.0).round() / 1000.0))
        .collect();
    let file = AverageFaceFile {
        format: FORMAT.into(),
        about: "Mean of every face fitted in the sources, its expression taken off through the rig (M⁰), and \
                of its mirror image, in the canonical frame \
                (rotation removed, centred on the mean vertex, mm with 63 mm between the eye centres), on the \
                468-vertex base mesh. Made by `caric-datagen average-face`."
            .into(),
        faces_averaged: count,
        sources,
        vertices,
    };
    let text = serde_json::to_string(&file).map_err(|e| e.to_string())?;
    std::fs::write(&args.out, text + "\n").map_err(|e| format!("cannot write {}: {e}", args.out.display()))?;
    eprintln!("wrote {} ({count} faces with mirrors)", args.out.display());
    Ok(())
}
