//! detailEnhance with the bundled detailNet: bad model files are errors that
//! name them; on a held-out face (biden.jpg, never trained on) rendered as
//! the training pairs are, the enhanced render is closer to the sharp one
//! than the blurry render is, and nothing outside the face changes.

use std::path::PathBuf;

use caric_imaging::{PhotoLimits, Plane, read_photo};
use caric_stages::caric_recon::CaricRecon;
use caric_stages::detail_enhance::{DetailNet, default_path, training_pair};
use caric_stages::sketch::{View, view_vertices};
use caric_stages::{ShapeRec, ShapeRecOptions};
use caric_testkit::fixtures::fixture;
use glam::Vec3;

fn load_error(path: &std::path::Path) -> String {
    match DetailNet::load(path) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_missing_corrupt_or_wrong_model_file_is_an_error_naming_it() {
    let dir = std::env::temp_dir().join(format!("detailnet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("none.onnx");
    let e = load_error(&missing);
    assert!(
        e.contains(&missing.display().to_string()) && e.contains("cannot read"),
        "{e}"
    );
    let corrupt = dir.join("corrupt.onnx");
    let bytes = std::fs::read(default_path()).unwrap();
    std::fs::write(&corrupt, &bytes[..bytes.len() / 3]).unwrap();
    let e = load_error(&corrupt);
    assert!(
        e.contains(&corrupt.display().to_string()) && e.contains("cannot load"),
        "{e}"
    );
    // caricNet's file is a valid model of the wrong signature.
    let other = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/caricnet/caricnet.onnx");
    let e = load_error(&other);
    assert!(e.contains("caricnet.onnx") && e.contains("input"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(DetailNet::load(&default_path()).is_ok());
}

/// Mean squared error over the mask, 0–255 units, per colour sample.
fn mse(a: &Plane<[f32; 3]>, b: &Plane<[f32; 3]>, mask: &Plane<bool>) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for i in (0..mask.data.len()).filter(|&i| mask.data[i]) {
        sum += (0..3)
            .map(|c| f64::from(a.data[i][c] - b.data[i][c]).powi(2))
            .sum::<f64>();
        n += 3;
    }
    sum / n as f64
}

#[test]
fn on_a_held_out_face_the_enhanced_render_is_closer_to_the_sharp_one() {
    let photo = read_photo(&fixture("biden.jpg"), PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&photo).unwrap().remove(0);
    let topo = sr.topology().clone();
    let refined = &topo.refined;
    let nv = refined.num_vertices();
    let recon = CaricRecon::new(
        &topo,
        &fit.mesh.vtx2xyz,
        &fit.frame,
        &view_vertices(refined, View::Front),
        &view_vertices(refined, View::Side),
    )
    .unwrap();
    // A bigger nose (λ 1.6 at the tip, σ 20 mm) and the face zoomed by 1.8, as
    // one of the generator's levels: I_d is the photo downsampled by s = 1.8.
    let canon = |p: [f32; 3]| fit.frame.to_canonical(Vec3::from(p));
    let tip = canon(fit.landmarks.vtx2xyz[4]);
    let lambda: Vec<f64> = (0..recon.num_vertices())
        .map(|v| {
            if v < nv {
                1.0 + 0.6 * f64::from((-canon(fit.mesh.vtx2xyz[v]).distance_squared(tip) / 800.0).exp())
            } else {
                1.0
            }
        })
        .collect();
    let c = fit.frame.translation;
    let zoom = 1.8f32;
    let x: Vec<[f32; 3]> = recon
        .exaggerate(&lambda)
        .unwrap()
        .iter()
        .map(|p| (c + zoom * (Vec3::from(p.map(|v| v as f32)) - c)).to_array())
        .collect();
    let m2xy: Vec<[f32; 2]> = fit.mesh.vtx2xyz[..nv].iter().map(|p| [p[0], p[1]]).collect();
    let pair = training_pair(&photo, &m2xy, &x, &refined.tri2vtx, [f64::from(zoom); 2]);

    let net = DetailNet::load(&default_path()).unwrap();
    let out = net.enhance(&pair.blurry, &pair.mask).unwrap();
    assert_eq!((out.width, out.height), (pair.blurry.width, pair.blurry.height));
    assert!(
        out.data
            .iter()
            .flatten()
            .all(|c| c.is_finite() && (0.0..=255.0).contains(c))
    );
    for i in (0..out.data.len()).filter(|&i| !pair.mask.data[i]) {
        assert_eq!(out.data[i], pair.blurry.data[i], "pixel {i} outside the face changed");
    }
    let (before, after) = (
        mse(&pair.blurry, &pair.sharp, &pair.mask),
        mse(&out, &pair.sharp, &pair.mask),
    );
    eprintln!("held-out biden.jpg, s = {zoom}: MSE to I_s {before:.2} (I_b) → {after:.2} (enhanced)");
    assert!(after < 0.95 * before, "MSE {before:.2} → {after:.2}");
    let changed = (0..out.data.len())
        .filter(|&i| pair.mask.data[i] && out.data[i] != pair.blurry.data[i])
        .count();
    assert!(
        changed * 2 > pair.mask.data.iter().filter(|&&m| m).count(),
        "detail added to most of the face"
    );
}
