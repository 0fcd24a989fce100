//! The interactive loop on a real fitted face: erase and redraw a curve, the
//! mesh follows exactly; refused strokes change nothing; undo brings M0
//! back; the side view edits depth.

use std::path::PathBuf;

use caric_imaging::{PhotoLimits, read_photo};

use caric_stages::session::{Infer, Session, SessionEvent};
use caric_stages::sketch::{Tool, View};
use caric_stages::{ShapeRec, ShapeRecOptions};

fn session() -> Session {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/obama.jpg");
    let photo = read_photo(&path, PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fit = sr.run(&photo).unwrap().remove(0);
    Session::new(
        sr.topology().clone(),
        fit,
        photo.width(),
        photo.height(),
        Infer::Naive,
        None,
    )
    .unwrap()
}

use caric_testkit::client::pen_stroke as stroke;

fn curve(s: &Session, view: View, key: &str) -> Vec<[f32; 2]> {
    s.curves(view).get(key).unwrap().points.clone()
}

/// A stroke through points `from..=to` (indices, wrapping) of a closed curve,
/// pushed `scale` times away from `centre`.
fn along(points: &[[f32; 2]], from: usize, to: usize, centre: [f32; 2], scale: f32) -> Vec<[f32; 2]> {
    let n = points.len();
    let mut out = Vec::new();
    let mut i = from;
    loop {
        let p = points[i];
        out.push([
            centre[0] + scale * (p[0] - centre[0]),
            centre[1] + scale * (p[1] - centre[1]),
        ]);
        if i == to {
            break;
        }
        i = (i + 1) % n;
    }
    out
}

fn centre(points: &[[f32; 2]]) -> [f32; 2] {
    let n = points.len() as f32;
    [
        points.iter().map(|p| p[0]).sum::<f32>() / n,
        points.iter().map(|p| p[1]).sum::<f32>() / n,
    ]
}

/// Erases the lower half of the silhouette on the subject's left (image
/// right: points below the centre and right of it) and redraws it 12 %
/// wider; the indices of the run, and the draw's timings.
fn widen_lower_right_jaw(s: &mut Session) -> (Vec<usize>, caric_stages::session::StageTimings) {
    let sil = curve(s, View::Front, "silhouette");
    let c = centre(&sil);
    let n = sil.len();
    let lower_right: Vec<usize> = (0..n)
        .filter(|&i| sil[i][1] > c[1] + 20.0 && sil[i][0] > c[0] + 30.0)
        .collect();
    let (a, b) = (*lower_right.first().unwrap(), *lower_right.last().unwrap());
    s.apply(&stroke(View::Front, Tool::Erase, &along(&sil, a, b, c, 1.0)))
        .unwrap();
    // Redraw from the kept neighbour before the run to the one after it, 12 % wider.
    let redraw = along(&sil, (a + n - 1) % n, (b + 1) % n, c, 1.0);
    let widened: Vec<[f32; 2]> = redraw.iter().map(|p| [c[0] + 1.12 * (p[0] - c[0]), p[1]]).collect();
    let mut stroke_pts = vec![redraw[0]];
    stroke_pts.extend(&widened[1..widened.len() - 1]);
    stroke_pts.push(*redraw.last().unwrap());
    let timings = s.apply(&stroke(View::Front, Tool::Draw, &stroke_pts)).unwrap();
    (lower_right, timings)
}

#[test]
fn redrawing_the_jaw_wider_moves_the_mesh_to_the_stroke() {
    let mut s = session();
    let m0 = s.mesh().to_vec();
    let sil = curve(&s, View::Front, "silhouette");
    let c = centre(&sil);
    let n = sil.len();
    let (lower_right, timings) = widen_lower_right_jaw(&mut s);
    assert!(timings.caric_recon_ms > 0.0);
    let after = curve(&s, View::Front, "silhouette");
    // The redrawn points moved outward; the others stayed (within 0.5 px).
    let moved: f32 = lower_right.iter().map(|&i| after[i][0] - sil[i][0]).sum::<f32>() / lower_right.len() as f32;
    assert!(moved > 5.0, "jaw moved {moved} px");
    let far_left: Vec<usize> = (0..n).filter(|&i| sil[i][0] < c[0] - 30.0).collect();
    for &i in &far_left {
        assert!(
            (after[i][0] - sil[i][0]).abs() < 0.5 && (after[i][1] - sil[i][1]).abs() < 0.5,
            "point {i} moved"
        );
    }
    // The mesh is where the sketch says: M_c's curve is the sketch's curve.
    let sketched = &s.sketch(View::Front).curves()[0];
    assert_eq!(sketched.key, "silhouette");
    for (p, q) in sketched.points.iter().zip(&after) {
        assert!((p[0] - q[0]).abs() < 1e-3 && (p[1] - q[1]).abs() < 1e-3);
    }
    // Undo twice: back to M0.
    s.apply(&SessionEvent::Undo).unwrap();
    s.apply(&SessionEvent::Undo).unwrap();
    let worst = s
        .mesh()
        .iter()
        .zip(&m0)
        .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f32::max))
        .fold(0.0, f32::max);
    assert!(worst < 1e-3, "undo left the mesh {worst} px from M0");
    assert!(s.apply(&SessionEvent::Undo).is_err());
    s.apply(&SessionEvent::Redo).unwrap();
    s.apply(&SessionEvent::Redo).unwrap();
    let redone = curve(&s, View::Front, "silhouette");
    assert!(
        redone
            .iter()
            .zip(&after)
            .all(|(p, q)| (p[0] - q[0]).abs() < 1e-3 && (p[1] - q[1]).abs() < 1e-3)
    );
}

#[test]
fn refused_events_change_nothing() {
    let mut s = session();
    let before = s.mesh().to_vec();
    let nose = curve(&s, View::Front, "nose");
    // Draw with nothing erased; a one-sample stroke; a stroke outside the
    // photo; a side-view stroke while the front is shown.
    assert!(s.apply(&stroke(View::Front, Tool::Draw, &nose[..5])).is_err());
    assert!(s.apply(&stroke(View::Front, Tool::Erase, &nose[..1])).is_err());
    assert!(
        s.apply(&stroke(View::Front, Tool::Erase, &[[-5.0, 10.0], [20.0, 10.0]]))
            .is_err()
    );
    assert!(s.apply(&stroke(View::Side, Tool::Erase, &nose[..5])).is_err());
    assert!(
        s.apply(&stroke(View::Front, Tool::Erase, &[[f32::NAN, 1.0], [2.0, 2.0]]))
            .is_err()
    );
    assert_eq!(s.mesh(), &before[..]);
    // Still usable afterwards.
    s.apply(&stroke(View::Front, Tool::Erase, &nose[2..6])).unwrap();
}

#[test]
fn the_side_view_edits_depth() {
    let mut s = session();
    let m0 = s.mesh().to_vec();
    s.apply(&SessionEvent::SwitchView(View::Side)).unwrap();
    let profile = curve(&s, View::Side, "profile");
    // The nose part of the profile: its most forward (smallest u) point and
    // a few on each side.
    let tip = (0..profile.len())
        .min_by(|&a, &b| profile[a][0].total_cmp(&profile[b][0]))
        .unwrap();
    let run: Vec<[f32; 2]> = profile[tip - 6..=tip + 6].to_vec();
    s.apply(&stroke(View::Side, Tool::Erase, &run[1..run.len() - 1]))
        .unwrap();
    // Redraw the nose 10 px further forward, joining the same neighbours.
    let mut redraw = vec![run[0]];
    for (k, p) in run[1..run.len() - 1].iter().enumerate() {
        let bump = 10.0 * (1.0 - ((k as f32 + 1.0) / 6.0 - 1.0).abs());
        redraw.push([p[0] - bump, p[1]]);
    }
    redraw.push(*run.last().unwrap());
    s.apply(&stroke(View::Side, Tool::Draw, &redraw)).unwrap();
    let after = curve(&s, View::Side, "profile");
    // The mesh's profile is the sketch's, point for point; the redrawn run
    // (resampled onto its vertices by arc length) came forward.
    let sketched = &s.sketch(View::Side).curves()[0];
    assert_eq!(sketched.key, "profile");
    for (p, q) in sketched.points.iter().zip(&after) {
        assert!((p[0] - q[0]).abs() < 1e-3 && (p[1] - q[1]).abs() < 1e-3);
    }
    assert!(
        after[tip][0] < profile[tip][0] - 3.0,
        "tip u {} → {}",
        profile[tip][0],
        after[tip][0]
    );
    // The nose tip came toward the camera in the photo's own depth.
    let base_tip = 4;
    assert!(s.mesh()[base_tip][2] < m0[base_tip][2] - 3.0);
    // Switching back redraws the front curves from the new mesh.
    s.apply(&SessionEvent::SwitchView(View::Front)).unwrap();
    assert_eq!(s.view(), View::Front);
}

#[test]
fn a_session_opens_on_the_face_asked_for_or_says_why_not() {
    use caric_stages::FaceChoice;
    use caric_stages::session::{Infer, OpenError};
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/group.jpg");
    let photo = read_photo(&path, PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fits = sr.run(&photo).unwrap();
    let count = fits.len();
    assert!(count >= 3, "{count} faces");
    let open = |fits: Vec<_>, choice: FaceChoice| {
        Session::on_face(
            sr.topology().clone(),
            fits,
            &choice,
            photo.width(),
            photo.height(),
            Infer::Naive,
            None,
        )
    };
    // By number, and by a box that finds the same face whatever its number.
    let (session, chosen) = open(fits.clone(), FaceChoice { index: 2, bbox: None }).unwrap();
    assert_eq!((chosen, session.fit().detection.bbox), (2, fits[2].detection.bbox));
    let (_, by_box) = open(
        fits.clone(),
        FaceChoice {
            index: 0,
            bbox: Some(fits[2].detection.bbox),
        },
    )
    .unwrap();
    assert_eq!(by_box, 2);
    assert!(
        matches!(open(fits.clone(), FaceChoice { index: count, bbox: None }), Err(OpenError::NoSuchFace { index, count: c }) if index == count && c == count)
    );
    let far = [-500.0, -500.0, -400.0, -400.0];
    assert!(matches!(
        open(
            fits.clone(),
            FaceChoice {
                index: 0,
                bbox: Some(far)
            }
        ),
        Err(OpenError::NoFaceAtBox { .. })
    ));
    assert!(matches!(
        open(Vec::new(), FaceChoice { index: 0, bbox: None }),
        Err(OpenError::NoFace)
    ));
}

/// The largest distance between matching points of two curves, px.
fn moved(a: &[[f32; 2]], b: &[[f32; 2]]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f32::max)
}

#[test]
fn auto_draws_the_face_s_difference_from_the_average_exaggerated_as_one_undoable_edit() {
    let mut s = session();
    let keys = [
        (View::Front, "nose"),
        (View::Front, "silhouette"),
        (View::Side, "profile"),
    ];
    let before: Vec<_> = keys.iter().map(|&(v, k)| curve(&s, v, k)).collect();
    // Strength 0: the face itself, drawn (an undo step that moves nothing).
    let (front0, side0) = s.auto_curves(0.0).unwrap();
    for (&(view, key), b) in keys.iter().zip(&before) {
        let c = if view == View::Front { &front0 } else { &side0 };
        assert!(moved(&c.get(key).unwrap().points, b) < 1e-2, "{key} at strength 0");
    }
    // The difference grows with the strength, linearly.
    let (f1, s1) = s.auto_curves(0.5).unwrap();
    let (f2, s2) = s.auto_curves(1.0).unwrap();
    for (&(view, key), b) in keys.iter().zip(&before) {
        let (a, c) = if view == View::Front { (&f1, &f2) } else { (&s1, &s2) };
        let (half, whole) = (
            moved(&a.get(key).unwrap().points, b),
            moved(&c.get(key).unwrap().points, b),
        );
        assert!(half > 1.0, "{key} moves at strength 0.5: {half} px");
        assert!(
            (whole / half - 2.0).abs() < 0.05,
            "{key}: {whole} px at 1, {half} px at 0.5"
        );
    }
    // Applied: both views' curves of M_c where auto drew them, in one edit.
    s.apply(&SessionEvent::Auto { strength: 1.0 }).unwrap();
    for (&(view, key), b) in keys.iter().zip(&before) {
        let want = if view == View::Front { &f2 } else { &s2 };
        let got = curve(&s, view, key);
        assert!(
            moved(&got, &want.get(key).unwrap().points) < 1.0,
            "{key} follows the auto curves"
        );
        assert!(moved(&got, b) > 1.0, "{key} changed");
    }
    // One undo takes both views back; redo puts both again.
    s.apply(&SessionEvent::Undo).unwrap();
    for (&(view, key), b) in keys.iter().zip(&before) {
        assert!(moved(&curve(&s, view, key), b) < 1e-2, "{key} after undo");
    }
    assert!(s.apply(&SessionEvent::Undo).is_err(), "the auto was the only edit");
    s.apply(&SessionEvent::Redo).unwrap();
    assert!(moved(&curve(&s, View::Front, "nose"), &f2.get("nose").unwrap().points) < 1.0);
    // Out of range: refused, nothing changes.
    let now = curve(&s, View::Front, "nose");
    for bad in [-0.5, 2.5, f64::NAN] {
        assert!(s.apply(&SessionEvent::Auto { strength: bad }).is_err(), "{bad}");
    }
    assert_eq!(curve(&s, View::Front, "nose"), now);
}

#[test]
fn auto_leaves_what_the_user_drew_or_erased_theirs() {
    let mut s = session();
    let (run, _) = widen_lower_right_jaw(&mut s);
    let drawn = curve(&s, View::Front, "silhouette");
    let n = drawn.len();
    s.apply(&SessionEvent::Auto { strength: 1.5 }).unwrap();
    let after = curve(&s, View::Front, "silhouette");
    for &i in &run {
        let d = (after[i][0] - drawn[i][0]).hypot(after[i][1] - drawn[i][1]);
        // Within a pixel: the side view's handles (all drawn by the auto)
        // move the face's depth, which shifts a turned face's photo x a little.
        assert!(d < 1.0, "drawn point {i} moved {d} px");
    }
    let others = (0..n)
        .filter(|i| !run.contains(i))
        .map(|i| (after[i][0] - drawn[i][0]).hypot(after[i][1] - drawn[i][1]));
    assert!(others.fold(0.0, f32::max) > 1.0, "the rest of the jaw took the auto");
}
