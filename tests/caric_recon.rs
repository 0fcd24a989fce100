//! caricRecon on a real fitted face: λ = 1 gives M0 back, λ > 1 on a region
//! sharpens it and leaves far regions alone (and every opening as open as
//! it was),
//! and handle deformation puts the curves exactly where the sketch does, in
//! both views.

use std::path::PathBuf;

use caric_geometry::{cotmatrix, laplacian_coordinates};
use caric_imaging::{PhotoLimits, read_photo};
use caric_stages::caric_recon::{CaricRecon, Opening, Released, VertexTarget};
use caric_stages::refinement::mean_opening;
use caric_stages::shape_rec::FaceFit;
use caric_stages::sketch::{SideView, View, view_vertices};
use caric_stages::{FaceTopology, ShapeRec, ShapeRecOptions};
use glam::{DVec3, Vec3};

fn fitted(name: &str) -> (FaceFit, std::sync::Arc<FaceTopology>) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures").join(name);
    let photo = read_photo(&path, PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&photo).unwrap().remove(0);
    (fit, sr.topology().clone())
}

fn recon(fit: &FaceFit, topo: &FaceTopology) -> CaricRecon {
    CaricRecon::new(
        topo,
        &fit.mesh.vtx2xyz,
        &fit.frame,
        &view_vertices(&topo.refined, View::Front),
        &view_vertices(&topo.refined, View::Side),
    )
    .unwrap()
}

fn m0(fit: &FaceFit) -> Vec<[f64; 3]> {
    fit.mesh.vtx2xyz.iter().map(|p| p.map(f64::from)).collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (DVec3::from(a) - DVec3::from(b)).length()
}

/// Refined vertices within `radius_mm` (canonical) of base vertex `centre`.
fn region(fit: &FaceFit, topo: &FaceTopology, centre: usize, radius_mm: f32) -> Vec<bool> {
    let c = |p: [f32; 3]| fit.frame.to_canonical(Vec3::from(p));
    let at = c(fit.landmarks.vtx2xyz[centre]);
    (0..fit.mesh.vtx2xyz.len())
        .map(|v| v < topo.refined.num_vertices() && c(fit.mesh.vtx2xyz[v]).distance(at) < radius_mm)
        .collect()
}

/// λ: 1 + `height` at base vertex `centre`, falling off as a Gaussian of
/// `sigma_mm` (canonical).
fn bump(fit: &FaceFit, centre: usize, height: f64, sigma_mm: f64) -> Vec<f64> {
    let c = |p: [f32; 3]| fit.frame.to_canonical(Vec3::from(p));
    let at = c(fit.landmarks.vtx2xyz[centre]);
    fit.mesh
        .vtx2xyz
        .iter()
        .map(|&p| 1.0 + height * (-f64::from(c(p).distance_squared(at)) / (2.0 * sigma_mm * sigma_mm)).exp())
        .collect()
}

#[test]
fn lambda_one_gives_m0_back() {
    let (fit, topo) = fitted("obama.jpg");
    let r = recon(&fit, &topo);
    let x = r.exaggerate(&vec![1.0; r.num_vertices()]).unwrap();
    let worst = x.iter().zip(&m0(&fit)).map(|(a, b)| dist(*a, *b)).fold(0.0, f64::max);
    assert!(worst < 1e-4, "λ = 1 moved a vertex by {worst} px");
}

#[test]
fn lambda_above_one_on_the_nose_sharpens_it_and_leaves_far_regions() {
    let (fit, topo) = fitted("obama.jpg");
    let r = recon(&fit, &topo);
    let nose = region(&fit, &topo, 4, 18.0);
    // A smooth bump, as the paper's λ fields are: 1.5 at the tip, σ = 8 mm.
    let lambda = bump(&fit, 4, 0.5, 8.0);
    let x = r.exaggerate(&lambda).unwrap();
    let x0 = m0(&fit);
    // The nose tip comes forward (toward the camera: z decreases).
    let tip = 4; // base vertex 4 is vertex 4 of the refined mesh
    assert!(
        x[tip][2] < x0[tip][2] - 2.0,
        "nose tip z {} → {}",
        x0[tip][2],
        x[tip][2]
    );
    // Far from the nose (over 45 mm away) vertices move, as a membrane
    // anchored at the ring does, but by under 30 % of the nose's own motion.
    let far = region(&fit, &topo, 4, 45.0);
    let worst_far = (0..topo.refined.num_vertices())
        .filter(|&v| !far[v])
        .map(|v| dist(x[v], x0[v]))
        .fold(0.0, f64::max);
    let moved_near = (0..topo.refined.num_vertices())
        .filter(|&v| nose[v])
        .map(|v| dist(x[v], x0[v]))
        .fold(0.0, f64::max);
    eprintln!("λ bump 1.5 on the nose: nose moves up to {moved_near:.1} px, far regions up to {worst_far:.2} px");
    assert!(moved_near > 10.0 && worst_far < 0.3 * moved_near);
    // Curvature (the Laplacian's magnitude, on M0's Laplacian) rises where λ does.
    let l = cotmatrix(&x0, &topo.skirted_tri2vtx());
    let (d0, d1) = (laplacian_coordinates(&l, &x0), laplacian_coordinates(&l, &x));
    let norm = |d: &[f64; 3]| DVec3::from(*d).length();
    let mean_ratio = |sel: &dyn Fn(usize) -> bool| {
        let (a, b) = (0..topo.refined.num_vertices())
            .filter(|&v| sel(v))
            .fold((0.0, 0.0), |(a, b), v| (a + norm(&d1[v]), b + norm(&d0[v])));
        a / b
    };
    let near_ratio = mean_ratio(&|v| nose[v]);
    let far_ratio = mean_ratio(&|v| !far[v]);
    eprintln!("|Lx| / |Lx0|: nose {near_ratio:.3}, far {far_ratio:.3}");
    assert!(near_ratio > 1.1 && (far_ratio - 1.0).abs() < 0.02);
}

#[test]
fn handles_are_met_exactly_in_the_front_view() {
    let (fit, topo) = fitted("obama.jpg");
    let r = recon(&fit, &topo);
    let x0 = m0(&fit);
    // Enlarge the nose outline by 15 % about its centre, in the photo.
    let nose = &topo.refined.curve(caric_stages::CurveName::Nose).vertices;
    let c = nose.iter().map(|&v| DVec3::from(x0[v])).sum::<DVec3>() / nose.len() as f64;
    let targets: Vec<VertexTarget> = nose
        .iter()
        .map(|&v| VertexTarget {
            vtx: v,
            target: [c.x + 1.15 * (x0[v][0] - c.x), c.y + 1.15 * (x0[v][1] - c.y)],
        })
        .collect();
    let x = r.deform(&x0, View::Front, &targets).unwrap();
    for t in &targets {
        let e = ((x[t.vtx][0] - t.target[0]).powi(2) + (x[t.vtx][1] - t.target[1]).powi(2)).sqrt();
        assert!(e < 1e-6, "handle {} off by {e} px", t.vtx);
    }
    // Every other handle stays put; depth is not touched in the front view.
    for &v in r.handle_vertices(View::Front) {
        if !nose.contains(&v) {
            assert!(dist(x[v], x0[v]) < 1e-6);
        }
    }
    assert!(x.iter().zip(&x0).all(|(a, b)| (a[2] - b[2]).abs() < 1e-9));
    // Inside the nose outline the surface follows: the tip moves little,
    // vertices between the outline and the cheeks move smoothly (no spikes).
    let worst = (0..x.len()).map(|v| dist(x[v], x0[v])).fold(0.0, f64::max);
    let biggest_target = targets
        .iter()
        .map(|t| ((t.target[0] - x0[t.vtx][0]).powi(2) + (t.target[1] - x0[t.vtx][1]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    assert!(
        worst <= biggest_target * 1.2,
        "a vertex moved {worst} px for targets of at most {biggest_target} px"
    );
}

#[test]
fn handles_are_met_exactly_in_the_side_view() {
    let (fit, topo) = fitted("obama.jpg");
    let r = recon(&fit, &topo);
    let x0 = m0(&fit);
    let side = SideView { frame: fit.frame };
    let project = |p: [f64; 3]| side.project(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
    // Pull the nose tip 8 mm further forward in the side view (toward −u).
    let tip = 4;
    let p = project(x0[tip]);
    let pull = 8.0 * fit.frame.scale;
    let targets = [VertexTarget {
        vtx: tip,
        target: [(p.x - pull) as f64, p.y as f64],
    }];
    let x = r.deform(&x0, View::Side, &targets).unwrap();
    let q = project(x[tip]);
    assert!(
        (q.x - (p.x - pull)).abs() < 1e-3 && (q.y - p.y).abs() < 1e-3,
        "{q:?} vs target"
    );
    // The tip moved toward the camera; its sideways position (the face's own
    // x) is untouched by a side-view edit.
    let own_x = |p: [f64; 3]| {
        fit.frame
            .to_canonical(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32))
            .x
    };
    assert!((own_x(x[tip]) - own_x(x0[tip])).abs() < 1e-3);
    assert!(x[tip][2] < x0[tip][2] - 0.8 * pull as f64);
}

#[test]
fn lambda_over_an_opening_keeps_it_as_open_as_it_was_unless_released() {
    // λ over the mouth once parted biden.jpg's closed lips (a nose drawn
    // forward in the side view: 10 px), and over an eye all but shut
    // obama3.jpg's (8.2 → 0.9 px): the opening is the expression's.
    // (photo, opening, λ's centre: a base vertex at the opening's middle.)
    let cases = [
        ("biden.jpg", Opening::Mouth, 13),
        ("obama3.jpg", Opening::Mouth, 13),
        ("obama3.jpg", Opening::RightEye, 159),
        ("biden.jpg", Opening::LeftEye, 386),
        ("biden.jpg", Opening::RightEye, 159),
    ];
    for (photo, opening, centre) in cases {
        let (fit, topo) = fitted(photo);
        let r = recon(&fit, &topo);
        let lambda = bump(&fit, centre, 0.8, 12.0);
        let rim = |x: &[[f64; 3]], opening: Opening| -> Vec<[f32; 2]> {
            topo.refined
                .curve(opening.rim())
                .vertices
                .iter()
                .map(|&v| [x[v][0] as f32, x[v][1] as f32])
                .collect()
        };
        let x0 = m0(&fit);
        let held = r.exaggerate(&lambda).unwrap();
        let mut released = Released::NONE;
        released.0[opening as usize] = true;
        let free = r.exaggerate_with(&lambda, released).unwrap();
        let [before, after, after_free] = [&x0, &held, &free].map(|x| mean_opening(&rim(x, opening)));
        let moved = topo
            .refined
            .curve(opening.rim())
            .vertices
            .iter()
            .map(|&v| dist(held[v], x0[v]))
            .fold(0.0, f64::max);
        eprintln!(
            "{photo} {opening:?}: λ bump 1.8 moves the rim up to {moved:.1} px; mean height {before:.2} px → {after:.2} held, {after_free:.2} released"
        );
        assert!(
            moved > 2.0,
            "{photo} {opening:?}: the rim was not exaggerated ({moved:.1} px)"
        );
        assert!(
            (after - before).abs() <= 0.05 * before + 0.2,
            "{photo} {opening:?}: the opening's height went {before:.2} → {after:.2} px"
        );
        // Released, the λ shapes the opening as it shapes the rest, and
        // the other openings stay held.
        assert!(
            (after_free - before).abs() > 2.0 * (after - before).abs() + 0.5,
            "{photo} {opening:?}: released, the opening went {before:.2} → {after_free:.2} px (held: {after:.2})"
        );
        for other in Opening::ALL.into_iter().filter(|&o| o != opening) {
            let [before, after] = [&x0, &free].map(|x| mean_opening(&rim(x, other)));
            assert!(
                (after - before).abs() <= 0.05 * before + 0.2,
                "{photo}: {opening:?} released, {other:?} went {before:.2} → {after:.2} px"
            );
        }
    }
}
