//! Photo synthesis end to end on a fixture photo: the render of the fit
//! itself gives the photo back; a recorded edit changes the face where it
//! edits and leaves the background far from the face as it was.

use std::path::PathBuf;

use caric_imaging::{Plane, PhotoLimits, read_photo};
use caric_stages::caric_infer::Exaggeration;
use caric_stages::detail_enhance::{self, DetailNet};
use caric_stages::render::render;
use caric_stages::replay;
use caric_stages::session::{Session, SessionEvent};
use caric_stages::synthesis::PhotoSynthesis;
use caric_stages::{CurveName, FaceFit, ShapeRec, ShapeRecOptions};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures").join(name)
}

fn fit(name: &str) -> (ShapeRec, FaceFit, Plane<[f32; 3]>) {
    let photo = read_photo(&fixture(name), PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&photo).unwrap().remove(0);
    (sr, fit, Plane::from_rgb(&photo))
}

/// PSNR (dB, peak 255) of `a` against `b` over `mask`.
fn psnr(a: &Plane<[f32; 3]>, b: &Plane<[f32; 3]>, mask: &Plane<bool>) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for ((p, q), &m) in a.data.iter().zip(&b.data).zip(&mask.data) {
        if m {
            sum += (0..3).map(|k| f64::from(p[k] - q[k]).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    10.0 * (255.0f64.powi(2) / (sum / n as f64).max(1e-12)).log10()
}

#[test]
fn rendering_the_fit_itself_gives_the_photo_back_inside_the_face() {
    let (sr, fit, photo) = fit("obama.jpg");
    let topo = sr.topology();
    let nv = topo.refined.num_vertices();
    let m = &fit.mesh.vtx2xyz[..nv];
    let uv: Vec<[f32; 2]> = m.iter().map(|p| [p[0], p[1]]).collect();
    let r = render(&photo, &uv, m, &topo.refined.tri2vtx, photo.width, photo.height);
    let covered = r.mask.data.iter().filter(|&&b| b).count();
    // The face is about a twentieth of this portrait.
    assert!(covered > photo.width * photo.height / 40, "{covered} pixels");
    let db = psnr(&r.color, &photo, &r.mask);
    println!("render of M = M_c: PSNR {db:.1} dB over {covered} pixels");
    assert!(db > 45.0, "PSNR {db:.1} dB");
}

#[test]
fn enlarging_the_nose_changes_the_nose_and_not_the_far_background() {
    let detailnet = DetailNet::load(&detail_enhance::default_path()).unwrap();
    let (sr, fit, photo) = fit("obama.jpg");
    let topo = sr.topology().clone();
    let script = replay::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/obama_enlarge_nose.jsonl")).unwrap();
    let (w, h) = (photo.width, photo.height);
    let mut session = Session::new(topo.clone(), fit.clone(), w as u32, h as u32, Exaggeration::NaiveDeform).unwrap();
    for e in &script.events {
        session.apply(&SessionEvent::from(e)).unwrap();
    }
    let per_photo = PhotoSynthesis::new(&topo, &fit.mesh.vtx2xyz, fit.frame, w, h).unwrap();
    let mut stages = Vec::new();
    let s = per_photo.synthesize(&topo, &photo, session.mesh(), &detailnet, |stage, _| stages.push(stage)).unwrap();
    assert_eq!(stages.len(), 5, "progress after every stage");
    let out = &s.result;
    assert_eq!((out.width, out.height), (w, h));
    assert!(out.data.iter().flatten().all(|c| c.is_finite() && (0.0..=255.0).contains(c)));

    // The nose: pixels inside M_c's nose outline (its bounding box, shrunk).
    let nose: Vec<[f32; 2]> =
        topo.refined.curve(CurveName::Nose).vertices.iter().map(|&v| [session.mesh()[v][0], session.mesh()[v][1]]).collect();
    let (x0, x1) = nose.iter().fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let (y0, y1) = nose.iter().fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    let diff = |x: usize, y: usize| -> f32 { (0..3).map(|k| (out.get(x, y)[k] - photo.get(x, y)[k]).abs()).sum::<f32>() / 3.0 };
    let (mut nose_diff, mut nose_n) = (0.0, 0);
    for y in y0 as usize..y1 as usize {
        for x in x0 as usize..x1 as usize {
            nose_diff += diff(x, y);
            nose_n += 1;
        }
    }
    let nose_diff = nose_diff / nose_n as f32;

    // Far: more than one face width from the face's centre.
    let sil: Vec<[f32; 3]> = topo.refined.curve(CurveName::Silhouette).vertices.iter().map(|&v| fit.mesh.vtx2xyz[v]).collect();
    let (sx0, sx1) = sil.iter().fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let cx = sil.iter().map(|p| p[0]).sum::<f32>() / sil.len() as f32;
    let cy = sil.iter().map(|p| p[1]).sum::<f32>() / sil.len() as f32;
    let far = sx1 - sx0;
    let (mut far_max, mut far_sum, mut far_n) = (0.0f32, 0.0, 0);
    for y in 0..h {
        for x in 0..w {
            if ((x as f32 - cx).powi(2) + (y as f32 - cy).powi(2)).sqrt() > far {
                let d = diff(x, y);
                far_max = far_max.max(d);
                far_sum += d;
                far_n += 1;
            }
        }
    }
    println!(
        "nose region: mean |ΔI| {nose_diff:.2}; far background ({far_n} px): mean {:.3}, max {far_max:.2}",
        far_sum / far_n as f32
    );
    assert!(far_n > 0);
    assert!(nose_diff > 4.0, "the nose region barely changed: {nose_diff}");
    assert!(far_sum / (far_n as f32) < 0.5 && far_max < 4.0, "far background changed: mean {}, max {far_max}", far_sum / far_n as f32);
}
