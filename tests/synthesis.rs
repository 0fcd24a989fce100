//! Photo synthesis end to end on a fixture photo: the render of the fit
//! itself gives the photo back; a recorded edit changes the face where it
//! edits and leaves the background far from the face as it was.

use std::path::PathBuf;

use caric_imaging::{Border, PhotoLimits, Plane, read_photo, sample_bilinear};

use caric_stages::detail_enhance::{self, DetailNet};
use caric_stages::render::render;
use caric_stages::session::{Infer, Session};
use caric_stages::synthesis::PhotoSynthesis;
use caric_stages::warping_3d::{WarpOptions, Warping3d};
use caric_stages::{FaceFit, ShapeRec, ShapeRecOptions};
use caric_testkit::fixtures::fixture;
use glam::Vec2;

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
    let r = render(&photo, &uv, None, m, &topo.refined.tri2vtx, photo.width, photo.height);
    let covered = r.mask.data.iter().filter(|&&b| b).count();
    // The face is about a twentieth of this portrait.
    assert!(covered > photo.width * photo.height / 40, "{covered} pixels");
    let db = psnr(&r.color, &photo, &r.mask);
    println!("render of M = M_c: PSNR {db:.1} dB over {covered} pixels");
    assert!(db > 45.0, "PSNR {db:.1} dB");
}

/// Each example script, synthesized: the picture is the photo's size, finite
/// and in range; where the script moved the face (pixels near the vertices
/// that moved 2 px or more) the picture changed; beyond the face's
/// surroundings (the box of M with its anchor ring, grown by its longer side
/// on every side: how far the warp reaches) it is the photo exactly. Inside
/// them the background moves with the face: a wider jaw widens the neck.
#[test]
fn every_example_script_changes_the_face_where_it_edits_and_not_the_far_background() {
    let detailnet = DetailNet::load(&detail_enhance::default_path()).unwrap();
    let (sr, fit, photo) = fit("obama.jpg");
    let topo = sr.topology().clone();
    let (w, h) = (photo.width, photo.height);
    let per_photo = PhotoSynthesis::new(&topo, &fit.mesh.vtx2xyz, fit.frame, w, h).unwrap();
    let nv = topo.refined.num_vertices();
    let (lo, hi) = fit
        .mesh
        .vtx2xyz
        .iter()
        .fold(([f32::MAX; 2], [f32::MIN; 2]), |(lo, hi), p| {
            ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
        });
    let grow = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let beyond = |x: f32, y: f32| x < lo[0] - grow || x > hi[0] + grow || y < lo[1] - grow || y > hi[1] + grow;
    for name in [
        "obama_enlarge_nose.jsonl",
        "obama_widen_jaw.jsonl",
        "obama_raise_brows.jsonl",
    ] {
        let script =
            caric_session::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts").join(name)).unwrap();
        let mut session = Session::new(topo.clone(), fit.clone(), w as u32, h as u32, Infer::Naive, None).unwrap();
        assert!(session.replay(&script).refused.is_empty(), "{name}");
        let mc = session.mesh();
        let mut stages = Vec::new();
        let s = per_photo
            .synthesize(&topo, &photo, mc, &detailnet, |stage, _| stages.push(stage))
            .unwrap();
        assert_eq!(stages.len(), 5, "{name}: progress after every stage");
        let out = &s.result;
        assert_eq!((out.width, out.height), (w, h));
        assert!(
            out.data
                .iter()
                .flatten()
                .all(|c| c.is_finite() && (0.0..=255.0).contains(c)),
            "{name}"
        );

        // Where the face moved: within 4 px of a vertex that moved 2 px or more.
        let mut edited = Plane::filled(w, h, false);
        for (p, q) in fit.mesh.vtx2xyz.iter().zip(&mc[..nv]) {
            if (p[0] - q[0]).hypot(p[1] - q[1]) >= 2.0 {
                let (x, y) = (q[0].round() as i64, q[1].round() as i64);
                for yy in (y - 4).max(0)..(y + 5).min(h as i64) {
                    for xx in (x - 4).max(0)..(x + 5).min(w as i64) {
                        edited.data[yy as usize * w + xx as usize] = true;
                    }
                }
            }
        }
        let diff = |i: usize| -> f32 { (0..3).map(|k| (out.data[i][k] - photo.data[i][k]).abs()).sum::<f32>() / 3.0 };
        let (mut e_sum, mut e_n, mut far_sum, mut far_n, mut far_max) = (0.0, 0, 0.0, 0, 0.0f32);
        for i in 0..w * h {
            let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
            if edited.data[i] {
                e_sum += diff(i);
                e_n += 1;
            } else if beyond(x, y) {
                far_sum += diff(i);
                far_max = far_max.max(diff(i));
                far_n += 1;
            }
        }
        let (edited_mean, far_mean) = (e_sum / e_n.max(1) as f32, far_sum / far_n.max(1) as f32);
        println!(
            "{name}: edited region ({e_n} px) mean |ΔI| {edited_mean:.2}; far background ({far_n} px) mean {far_mean:.3}, max {far_max:.2}"
        );
        assert!(e_n > 200, "{name}: the script moved almost nothing ({e_n} px)");
        assert!(
            edited_mean > 4.0,
            "{name}: the edited region barely changed: {edited_mean}"
        );
        assert!(
            far_n > 10_000,
            "{name}: the photo has little beyond the face's surroundings ({far_n} px)"
        );
        assert_eq!(
            far_max, 0.0,
            "{name}: the background beyond the face's surroundings changed (mean {far_mean})"
        );
    }
}

/// A session keeps its last synthesis: asked again with no new event it
/// gives that one back; after an event, a new one of the new M_c.
#[test]
fn a_session_keeps_its_last_synthesis() {
    let detailnet = DetailNet::load(&detail_enhance::default_path()).unwrap();
    let (sr, fit, photo) = fit("obama.jpg");
    let (w, h) = (photo.width as u32, photo.height as u32);
    let mut session = Session::new(sr.topology().clone(), fit, w, h, Infer::Naive, None).unwrap();
    assert!(session.last_synthesis().is_none());
    let mut runs = 0;
    let first = session
        .synthesize(&photo, &detailnet, |_, _| runs += 1)
        .unwrap()
        .result
        .clone();
    session.synthesize(&photo, &detailnet, |_, _| runs += 1).unwrap();
    assert_eq!(runs, 5, "the second request re-ran stages");
    let script =
        caric_session::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/obama_enlarge_nose.jsonl"))
            .unwrap();
    assert!(session.replay(&script).refused.is_empty());
    let second = session
        .synthesize(&photo, &detailnet, |_, _| runs += 1)
        .unwrap()
        .result
        .clone();
    assert_eq!(runs, 10);
    assert_ne!(first, second);
    assert_eq!(session.last_synthesis().unwrap().result, second);
}

/// The interactive preview: the warped photo at the client's size — the
/// photo itself scaled before any edit, and after one, the half-size image
/// of the full-size 3dWarping result.
#[test]
fn the_preview_is_the_warp_at_the_clients_size() {
    let (sr, fit, photo) = fit("obama.jpg");
    let (w, h) = (photo.width, photo.height);
    let mut session = Session::new(sr.topology().clone(), fit, w as u32, h as u32, Infer::Naive, None).unwrap();
    let (pw, ph) = (w / 2, h / 2);
    let before = session.preview(&photo, pw, ph, None).unwrap();
    assert_eq!((before.width, before.height), (pw, ph));
    let at = |p: &Plane<[f32; 3]>, x: usize, y: usize| p.get(x, y).iter().sum::<f32>() / 3.0;
    // Unedited: the photo scaled, sampled bilinearly at each preview pixel's centre.
    let (qx, qy) = (w as f32 / pw as f32, h as f32 / ph as f32);
    for (x, y) in [(10, 10), (pw / 2, ph / 3), (pw - 5, ph - 5)] {
        let want = sample_bilinear(
            &photo,
            Vec2::new((x as f32 + 0.5) * qx, (y as f32 + 0.5) * qy),
            Border::Replicate,
        );
        let got = before.get(x, y);
        assert!(
            (0..3).all(|k| (got[k] - want[k]).abs() < 0.01),
            "({x}, {y}): {got:?} vs {want:?}"
        );
    }
    let script =
        caric_session::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/obama_enlarge_nose.jsonl"))
            .unwrap();
    assert!(session.replay(&script).refused.is_empty());
    let after = session.preview(&photo, pw, ph, None).unwrap();
    let full = session.preview(&photo, w, h, None).unwrap();
    let changed = (0..pw * ph)
        .filter(|&i| (0..3).any(|k| (after.data[i][k] - before.data[i][k]).abs() > 2.0))
        .count();
    assert!(changed > 1000, "the nose edit changed {changed} preview pixels");
    // Half size agrees with the full-size warp, block for block, on the mean.
    let (mut d, mut n) = (0.0f32, 0);
    for y in 0..ph {
        for x in 0..pw {
            let block = (at(&full, 2 * x, 2 * y)
                + at(&full, 2 * x + 1, 2 * y)
                + at(&full, 2 * x, 2 * y + 1)
                + at(&full, 2 * x + 1, 2 * y + 1))
                / 4.0;
            d += (at(&after, x, y) - block).abs();
            n += 1;
        }
    }
    assert!(d / (n as f32) < 1.5, "mean |half − full/2| {}", d / n as f32);
}

/// A 6.5-megapixel portrait (obama.jpg scaled 2.5×, a face box of about 700
/// px): the result is the photo's size, the far background untouched, and
/// bgFusing's cut on the coarser grid (with its full-resolution refinement
/// along the seam) fuses as the full-resolution cut does. The pictures are
/// written to the target's scratch space for looking at.
#[test]
fn a_large_photo_synthesizes_at_full_size_and_its_coarse_cut_fuses_as_the_full_one() {
    use caric_imaging::image::imageops;
    use caric_stages::bg_fusing::{FusingParams, bg_fusing};
    use caric_stages::caric_recon::CaricRecon;
    use caric_stages::sketch::{View, view_vertices};
    use glam::Vec3;

    let small = read_photo(&fixture("obama.jpg"), PhotoLimits::default()).unwrap();
    let img = imageops::resize(
        &small,
        small.width() * 5 / 2,
        small.height() * 5 / 2,
        imageops::FilterType::Triangle,
    );
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&img).unwrap().remove(0);
    let topo = sr.topology().clone();
    let photo = Plane::from_rgb(&img);
    let (w, h) = (photo.width, photo.height);
    let level = &topo.refined;
    let recon = CaricRecon::new(
        &topo,
        &fit.mesh.vtx2xyz,
        &fit.frame,
        &view_vertices(level, View::Front),
        &view_vertices(level, View::Side),
    )
    .unwrap();
    // λ: the nose and the jaw exaggerated (bumps in canonical mm).
    let canon = |p: [f32; 3]| fit.frame.to_canonical(Vec3::from(p));
    let (tip, chin) = (canon(fit.landmarks.vtx2xyz[4]), canon(fit.landmarks.vtx2xyz[152]));
    let bump = |p: Vec3, c: Vec3, s: f32| f64::from((-(p.distance_squared(c)) / (2.0 * s * s)).exp());
    let lambda: Vec<f64> = fit
        .mesh
        .vtx2xyz
        .iter()
        .map(|&p| 1.0 + 1.0 * bump(canon(p), tip, 10.0) + 0.6 * bump(canon(p), chin, 30.0))
        .collect();
    let mc: Vec<[f32; 3]> = recon
        .exaggerate(&lambda)
        .unwrap()
        .iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    let detailnet = DetailNet::load(&detail_enhance::default_path()).unwrap();
    let per_photo = PhotoSynthesis::new(&topo, &fit.mesh.vtx2xyz, fit.frame, w, h).unwrap();
    let s = per_photo.synthesize(&topo, &photo, &mc, &detailnet, |_, _| ()).unwrap();
    assert_eq!((s.result.width, s.result.height), (w, h));
    let window = s.window;
    // Beyond the mesh's box grown by its own size, as for the portrait.
    let (lo, hi) = fit
        .mesh
        .vtx2xyz
        .iter()
        .fold(([f32::MAX; 2], [f32::MIN; 2]), |(lo, hi), p| {
            ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
        });
    let grow = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let far: Vec<usize> = (0..w * h)
        .filter(|&i| {
            let (x, y) = ((i % w) as f32 + 0.5, (i / w) as f32 + 0.5);
            x < lo[0] - grow || x > hi[0] + grow || y < lo[1] - grow || y > hi[1] + grow
        })
        .collect();
    assert!(far.len() > 50_000, "{} far pixels", far.len());
    let far_max = far
        .iter()
        .map(|&i| {
            (0..3)
                .map(|k| (s.result.data[i][k] - photo.data[i][k]).abs())
                .fold(0.0, f32::max)
        })
        .fold(0.0, f32::max);
    assert_eq!(far_max, 0.0, "the background far from the face changed");

    // The face's box is well over the cut size: the coarse cut ran.
    let face_side = window.width().max(window.height());
    assert!(
        face_side > 2 * FusingParams::default().cut_size,
        "window {face_side} px"
    );
    let bg = s.warped.clone();
    let full = bg_fusing(
        &s.enhanced,
        &s.face,
        &bg,
        &s.keep_bg,
        &FusingParams {
            cut_size: usize::MAX,
            ..FusingParams::default()
        },
    )
    .unwrap();
    let coarse = &s.fused;
    let mut d: Vec<f32> = full
        .image
        .data
        .iter()
        .zip(&coarse.image.data)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).sum::<f32>() / 3.0)
        .collect();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("large-photo");
    std::fs::create_dir_all(&out).unwrap();
    for (name, plane) in [
        ("fused_coarse_cut.png", &coarse.image),
        ("fused_full_cut.png", &full.image),
        ("result.png", &s.result),
    ] {
        plane.to_rgb().save(out.join(name)).unwrap();
    }
    let mean = d.iter().sum::<f32>() / d.len() as f32;
    d.sort_by(f32::total_cmp);
    let p99 = d[d.len() * 99 / 100];
    println!(
        "coarse vs full cut over the {}×{} window: mean |Δ| {mean:.3}, p99 {p99:.2}, max {:.1} (pictures in {})",
        window.width(),
        window.height(),
        d[d.len() - 1],
        out.display()
    );
    assert!(
        mean < 0.5 && p99 < 4.0,
        "coarse cut fuses unlike the full one: mean {mean}, p99 {p99}"
    );

    // A face this large is warped on cells that grow with it (40 across):
    // the photo must still go where M_c's visible vertices do (the outline
    // among them), about as closely as on 16 px cells (56 across it).
    let nv = topo.refined.num_vertices();
    let ring: Vec<usize> = (nv..fit.mesh.vtx2xyz.len()).collect();
    let side = window.width().max(window.height()) as f32;
    let warping = |cells_per_face: f32| {
        Warping3d::new(
            w,
            h,
            &fit.mesh.vtx2xyz,
            &topo.skirted_tri2vtx(),
            &ring,
            &WarpOptions {
                max_cells_per_face: cells_per_face,
                ..WarpOptions::default()
            },
        )
        .unwrap()
    };
    let fine = warping(side / 16.0);
    let seen: Vec<usize> = fine.drivers().iter().copied().filter(|&v| v < nv).collect();
    // How far the warp takes those vertices from M_c's, px: median, p90.
    let misses = |grid: &caric_stages::warping_3d::DeformedGrid| {
        let mut d: Vec<f32> = seen
            .iter()
            .map(|&v| {
                let (p, q) = (fit.mesh.vtx2xyz[v], mc[v]);
                let f = grid.forward([p[0], p[1]]);
                (f[0] - q[0]).hypot(f[1] - q[1])
            })
            .collect();
        d.sort_by(f32::total_cmp);
        [d[d.len() / 2], d[d.len() * 9 / 10]]
    };
    let moved = seen
        .iter()
        .map(|&v| (mc[v][0] - fit.mesh.vtx2xyz[v][0]).hypot(mc[v][1] - fit.mesh.vtx2xyz[v][1]))
        .fold(0.0f32, f32::max);
    let (grown, fine) = (misses(&s.grid), misses(&fine.deform(&mc).unwrap()));
    println!(
        "M_c's vertices missed on 40 cells across the face by {grown:?} px, on 16 px cells {fine:?} px, of moves up to {moved:.1} px"
    );
    assert!(moved > 20.0, "the edit moved the outline {moved} px");
    assert!(
        // 24 across (a 1080p face's count) missed by twice the p90.
        grown[0] <= fine[0] + 0.5 && grown[1] <= 1.25 * fine[1] + 0.5,
        "the warp on grown cells misses the outline: {grown:?} px against {fine:?}"
    );
}

/// With no edit (M_c = M) the eyes and the open mouth come from the warped
/// photo, the face around them from the render, and their outlines must be
/// the photo's: the cut took each pixel whole from one or the other, so a
/// slanted lip stood in pixel steps against the teeth, and the render's
/// pixels along the outline, which read the photo across its edge (the fit
/// is a pixel or so off it), drew a light rim of teeth along the lip. Over
/// the pixels within 2 px of M's inner-lip and eye contours, the unedited
/// synthesis's PSNR against the photo, on the fixtures with teeth showing:
/// 61.5, 56.4 and 56.6 dB so, 67.8, 62.8 and 65.1 with the outline blended
/// and the openings grown by a pixel.
#[test]
fn unedited_openings_keep_the_photo_s_outline() {
    use caric_stages::CurveName;
    let detailnet = DetailNet::load(&detail_enhance::default_path()).unwrap();
    for (name, want) in [("obama_tilted.jpg", 64.0), ("obama.jpg", 59.0), ("astronaut.png", 62.0)] {
        let (sr, fit, photo) = fit(name);
        let topo = sr.topology();
        let m = &fit.mesh.vtx2xyz;
        let per_photo = PhotoSynthesis::new(topo, m, fit.frame, photo.width, photo.height).unwrap();
        let s = per_photo.synthesize(topo, &photo, m, &detailnet, |_, _| ()).unwrap();
        let outlines: Vec<Vec<[f32; 2]>> = [CurveName::RightEye, CurveName::LeftEye, CurveName::LipsInner]
            .iter()
            .map(|&c| {
                topo.refined
                    .curve(c)
                    .vertices
                    .iter()
                    .map(|&v| [m[v][0], m[v][1]])
                    .collect()
            })
            .collect();
        let near = |x: f32, y: f32| {
            outlines
                .iter()
                .any(|loop_| caric_geometry::polyline2::distance_to_polyline([x, y], loop_, true) <= 2.0)
        };
        let band = Plane::from_vec(
            photo.width,
            photo.height,
            (0..photo.width * photo.height)
                .map(|p| near((p % photo.width) as f32 + 0.5, (p / photo.width) as f32 + 0.5))
                .collect(),
        );
        let db = psnr(&s.result, &photo, &band);
        let count = band.data.iter().filter(|&&b| b).count();
        println!("{name}: the openings' outlines, {count} pixels: PSNR {db:.1} dB");
        assert!(count > 0, "{name}: no pixel near the openings' outlines");
        assert!(db >= want, "{name}: {db:.1} dB");
    }
}
