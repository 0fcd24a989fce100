//! `carictl edit --out / --stages / --compare`: the caricature photo, every
//! intermediate image of its synthesis, and the paper's two baselines.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use caric_imaging::overlay::draw_polyline;
use caric_imaging::{Plane, RgbImage};
use caric_stages::CurveName;
use caric_stages::detail_enhance::DetailNet;
use caric_stages::refinement::{EarOutlines, MouthFill, MouthTemplate, Refinement};
use caric_stages::session::Session;
use caric_stages::synthesis::SynthesisStage;
use caric_stages::warping_3d::{DeformedGrid, WarpOptions, warp_2d};

use crate::report;

/// Where to write what; every path optional.
pub struct Outputs<'a> {
    pub out: Option<&'a Path>,
    pub stages: Option<&'a Path>,
    pub compare: Option<&'a Path>,
    pub refine: Refinement,
}

/// The mouth fill `id` names (§6.2): a bundled template's, `auto`, or
/// `none`.
pub fn mouth_fill(id: &str) -> Result<MouthFill, String> {
    let templates: Vec<Arc<MouthTemplate>> = MouthTemplate::bundled().into_iter().map(Arc::new).collect();
    let id = if id == "none" { "" } else { id };
    MouthFill::choose(id, &templates).map_err(|e| e.to_string())
}

/// `--ear`'s file: `{"traced": [[x, y], …], "redrawn": [[x, y], …]}`.
pub fn read_ear(path: &Path) -> Result<EarOutlines, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    serde_json::from_str::<EarOutlines>(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Synthesizes I_c for the session's M_c and writes the outputs asked for.
pub fn write(outputs: &Outputs, session: &mut Session, photo: &RgbImage, detailnet: &DetailNet) -> Result<(), String> {
    let plane = Plane::from_rgb(photo);
    session
        .synthesize(&plane, detailnet, |stage: SynthesisStage, d: Duration| {
            eprintln!("carictl: {:<13} {:>8.1} ms", stage.name(), d.as_secs_f64() * 1e3);
        })
        .map_err(|e| e.to_string())?;
    let (topology, fit, mc) = (session.topology(), session.fit(), session.mesh());
    let s = session.last_synthesis().expect("synthesized above");
    let refined = outputs
        .refine
        .apply(&s.result, topology, &fit.mesh.vtx2xyz, mc)
        .map_err(|e| format!("refinement: {e}"))?;
    let result = refined.as_ref().unwrap_or(&s.result);
    if let Some(path) = outputs.out {
        report::save(&result.to_rgb(), path)?;
    }
    if let Some(dir) = outputs.stages {
        create(dir)?;
        let warped = s.warped_photo();
        // I^c_c in the photo: outside the window it is I^b_c.
        let mut fused = warped.clone();
        fused.paste(s.window, &s.fused.image);
        let seam = seam_overlay(&fused, &s.in_photo(&s.fused.foreground, false));
        let alpha = s.in_photo(&s.reshaded.alpha, 1.0).map(|&a| {
            // log2 α: 1 is mid-grey, ×2 white, ×½ black.
            let g = (128.0 + 127.0 * a.max(1e-3).log2()).clamp(0.0, 255.0);
            [g; 3]
        });
        for (name, img) in [
            ("1_textured_Itc.png", &s.in_photo(&s.textured.color, [0.0; 3])),
            ("2_enhanced_Ifc.png", &s.in_photo(&s.enhanced, [0.0; 3])),
            ("3_warped_Ibc.png", &warped),
            ("4_fused_Icc.png", &fused),
            ("4_seam.png", &seam),
            ("5_alpha.png", &alpha),
            ("6_result_Ic.png", &s.result),
        ] {
            report::save(&img.to_rgb(), &dir.join(name))?;
        }
        report::save(&grid_overlay(&warped, &s.grid), &dir.join("3_grid.png"))?;
        if let Some(r) = &refined {
            report::save(&r.to_rgb(), &dir.join("7_refined.png"))?;
        }
    }
    if let Some(dir) = outputs.compare {
        create(dir)?;
        // 2D-Warping: the front sketch's curve points alone, old → new.
        let curves: Vec<usize> = CurveName::ALL
            .iter()
            .flat_map(|&c| topology.refined.curve(c).vertices.clone())
            .collect();
        let from: Vec<[f32; 2]> = curves
            .iter()
            .map(|&v| [fit.mesh.vtx2xyz[v][0], fit.mesh.vtx2xyz[v][1]])
            .collect();
        let to: Vec<[f32; 2]> = curves.iter().map(|&v| [mc[v][0], mc[v][1]]).collect();
        let warp_2d = warp_2d(&plane, &from, &to, &WarpOptions::default()).map_err(|e| e.to_string())?;
        for (name, img) in [
            ("input.png", &plane),
            ("2d_warping.png", &warp_2d),
            ("3d_warping.png", &s.warped_photo()),
            ("ours.png", result),
        ] {
            report::save(&img.to_rgb(), &dir.join(name))?;
        }
    }
    Ok(())
}

fn create(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))
}

/// `image` (I^b_c) with 3dWarping's deformed grid over it: the solved
/// grid's rows and columns, in yellow, through the smooth grid's vertices,
/// so that a fold or a step in the warped photo can be matched to the grid
/// that made it.
fn grid_overlay(image: &Plane<[f32; 3]>, grid: &DeformedGrid) -> RgbImage {
    let mut out = image.to_rgb();
    let (nx, k) = (grid.columns, grid.subdivision);
    let ny = grid.deformed.len() / nx;
    let moved = |v: usize| {
        (grid.deformed[v][0] - grid.rest[v][0])
            .abs()
            .max((grid.deformed[v][1] - grid.rest[v][1]).abs())
            > 0.05
    };
    let mut draw = |line: Vec<usize>| {
        if line.iter().any(|&v| moved(v)) {
            let pts: Vec<[f32; 2]> = line.iter().map(|&v| grid.deformed[v]).collect();
            draw_polyline(&mut out, &pts, false, 0.6, [255, 220, 0]);
        }
    };
    for j in (0..ny).step_by(k) {
        draw((0..nx).map(|i| j * nx + i).collect());
    }
    for i in (0..nx).step_by(k) {
        draw((0..ny).map(|j| j * nx + i).collect());
    }
    out
}

/// `image` with the seam (the foreground region's border) drawn in green.
fn seam_overlay(image: &Plane<[f32; 3]>, foreground: &Plane<bool>) -> Plane<[f32; 3]> {
    let (w, h) = (image.width, image.height);
    let mut out = image.clone();
    for y in 0..h {
        for x in 0..w {
            let f = *foreground.get(x, y);
            let edge = (x + 1 < w && *foreground.get(x + 1, y) != f) || (y + 1 < h && *foreground.get(x, y + 1) != f);
            if edge {
                out.data[y * w + x] = [0.0, 255.0, 0.0];
            }
        }
    }
    out
}
