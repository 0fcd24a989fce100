//! The expression in caricRecon (§4.3): the neutral face exaggerated and
//! the photo's expression put back, and the expression drawn — the lower
//! lips drawn lower open the jaw, the corners drawn up smile — read by the
//! blendshape model on M_c.

use std::sync::Arc;

use caric_imaging::{PhotoLimits, read_photo};
use caric_stages::caric_infer::{CaricNet, CaricNetContext, caricnet};
use caric_stages::expression::face_expression::weight;
use caric_stages::expression::{BlendshapeNet, Blendshapes, RigShape, blendshapes};
use caric_stages::refinement::{CLOSED_RATIO, OPENED_RATIO, inner_lips, opening_ratio};
use caric_stages::session::{Infer, Session, SessionEvent};
use caric_stages::sketch::{Tool, View, view_curves};
use caric_stages::{FaceChoice, FaceFit, ShapeRec, ShapeRecOptions};
use caric_testkit::client::pen_stroke;
use caric_testkit::fixtures::fixture;
use glam::Vec3;

/// A session on `photo` as caricd opens one (caricNet, the photo's
/// expression taken off), and the blendshape model.
fn open(photo: &str) -> (Session, BlendshapeNet) {
    open_with(photo, true)
}

/// [`open`], with caricNet or (`with_caricnet` false) naiveDeform's λ = 1.
fn open_with(photo: &str, with_caricnet: bool) -> (Session, BlendshapeNet) {
    let img = read_photo(&fixture(photo), PhotoLimits::default()).unwrap();
    let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
    let fits = sr.run(&img).unwrap();
    let topology = sr.topology().clone();
    let context = Arc::new(CaricNetContext::bundled(&topology).unwrap());
    let infer = match with_caricnet {
        true => Infer::CaricNet(CaricNet::load(&caricnet::default_path()).unwrap(), context),
        false => Infer::Naive,
    };
    let net = BlendshapeNet::load(&blendshapes::default_path()).unwrap();
    let choice = FaceChoice { index: 0, bbox: None };
    let (s, _) = Session::on_face(topology, fits, &choice, img.width(), img.height(), infer, Some(&net)).unwrap();
    (s, net)
}

/// The blendshape model's reading of `mesh` (`#V×3`, the session's face
/// with its base vertices moved; irises moved with their nearest vertex).
fn read(net: &BlendshapeNet, fit: &FaceFit, mesh: &[[f32; 3]]) -> Blendshapes {
    net.measure_landmarks(&fit.with_caricature(mesh).landmarks).unwrap()
}

fn score(b: &Blendshapes, name: &str) -> f32 {
    b.get(name).unwrap()
}

/// Photo px: where `p` goes moved by `mm` along the face's own axes (x the
/// subject's right → left, y forehead → chin).
fn moved(fit: &FaceFit, p: [f32; 2], mm: [f32; 2]) -> [f32; 2] {
    let d = fit.frame.rotation * Vec3::new(mm[0], mm[1], 0.0) * fit.frame.scale;
    [p[0] + d.x, p[1] + d.y]
}

/// Erases along `eraser` (`view`'s pixels), then redraws every run of points
/// it erased (on any of the view's curves) that `field` (curve, point index, position →
/// new position) moves, from its kept neighbour before to the one after:
/// as a user redraws what they meant to change. Runs it leaves in place
/// stay erased (free to follow the mesh), as a closed mouth's upper inner
/// lip, which the eraser takes with the lower.
fn erase_and_redraw(
    s: &mut Session,
    view: View,
    eraser: &[[f32; 2]],
    field: impl Fn(&str, usize, [f32; 2]) -> [f32; 2],
) {
    let old = s.curves(view);
    if s.view() != view {
        s.apply(&SessionEvent::SwitchView(view)).unwrap();
    }
    s.apply(&pen_stroke(view, Tool::Erase, eraser)).unwrap();
    let sketch = s.sketch(view).curves();
    for c in sketch {
        let n = c.erased.len();
        let Some(kept) = (0..n).find(|&i| !c.erased[i]) else {
            continue;
        };
        let points = &old.get(c.key).unwrap().points;
        // Runs of erased points, walking the closed curve from a kept one.
        let mut i = kept;
        for _ in 0..n {
            let next = (i + 1) % n;
            if !c.erased[i] && c.erased[next] {
                let mut run = vec![points[i]];
                let mut j = next;
                let mut moves = false;
                while c.erased[j] {
                    let p = field(c.key, j, points[j]);
                    moves |= p != points[j];
                    run.push(p);
                    j = (j + 1) % n;
                }
                run.push(points[j]);
                if moves {
                    s.apply(&pen_stroke(view, Tool::Draw, &run)).unwrap();
                }
            }
            i = next;
        }
    }
}

/// The lips' corners (photo px): the outer lips' points furthest along the
/// face's x either way.
fn corners(s: &Session) -> [[f32; 2]; 2] {
    let fit = s.fit();
    let x = fit.frame.rotation.col(0);
    let lips = s.curves(View::Front).get("lips_outer").unwrap().points.clone();
    let along = |p: &[f32; 2]| p[0] * x.x + p[1] * x.y;
    let min = lips.iter().min_by(|a, b| along(a).total_cmp(&along(b))).unwrap();
    let max = lips.iter().max_by(|a, b| along(a).total_cmp(&along(b))).unwrap();
    [*min, *max]
}

/// Face-frame y (mm, down) of `mesh`'s vertex `v`.
fn down_mm(fit: &FaceFit, mesh: &[[f32; 3]], v: usize) -> f32 {
    fit.frame.to_canonical(Vec3::from(mesh[v])).y
}

const CHIN: usize = 152;
/// The outer lower lip's middle (MediaPipe's vertex).
const LOWER_LIP_MIDDLE: usize = 17;

#[test]
fn with_no_edit_the_mesh_is_the_photo_s_face_its_expression_included() {
    let (mut s, net) = open_with("obama.jpg", false);
    let m = s.fit().mesh.vtx2xyz.clone();
    assert_eq!(s.mesh(), &m[..]);
    // A lip stroke and its undo (λ = 1 throughout: naiveDeform): the
    // expression read from the lips, then the photo's again, through the
    // solves (M⁰ exaggerated by λ = 1, the photo's smile transferred back).
    let fit = s.fit().clone();
    let [right, _] = corners(&s);
    erase_and_redraw(
        &mut s,
        View::Front,
        &[right, moved(&fit, right, [-1.0, 0.0])],
        |key, _, p| {
            if key.starts_with("lips") {
                moved(&fit, p, [0.0, -3.0])
            } else {
                p
            }
        },
    );
    assert!(!s.expression().is_empty());
    assert_ne!(s.mesh(), &m[..]);
    while s.apply(&SessionEvent::Undo).is_ok() {}
    let worst = s
        .mesh()
        .iter()
        .zip(&m)
        .map(|(a, b)| Vec3::from(*a).distance(Vec3::from(*b)))
        .fold(0.0, f32::max);
    println!("after undo, M_c within {worst:.2e} px of M");
    assert!(s.expression().is_empty());
    // M⁰ goes through f32 (the mesh's type): rounding, a thousandth of a pixel.
    assert!(worst < 5e-3, "{worst} px");
    let smile = score(&read(&net, &fit, s.mesh()), "mouthSmileLeft");
    assert!(smile > 0.8, "the photo's smile: {smile}");
}

/// The script, on a closed mouth (biden.jpg reads jawOpen 0.02): the
/// lower halves of the outer and inner lip lines drawn lower, 12 mm in the
/// middle, the corners kept.
#[test]
fn drawing_the_lower_lips_lower_opens_the_jaw_and_drops_the_chin() {
    let (mut s, net) = open("biden.jpg");
    let fit = s.fit().clone();
    let m = fit.mesh.vtx2xyz.clone();
    let before = read(&net, &fit, &m);
    let [right, left] = corners(&s);
    let (mid_x, half) = (
        0.5 * (right[0] + left[0]),
        0.5 * Vec3::new(left[0] - right[0], left[1] - right[1], 0.0).length(),
    );
    // 12 mm at the middle, none at the corners.
    let drop = |p: [f32; 2]| {
        let t = (1.0 - ((p[0] - mid_x) / half).powi(2)).max(0.0);
        moved(&fit, p, [0.0, 12.0 * t])
    };
    // The lower halves, as the photo has them: the arc between a curve's
    // corners (MediaPipe's vertices) through its lower middle, away from
    // the corners.
    let curves = s.curves(View::Front);
    let level = &s.topology().refined;
    let lower = |key: &str| -> Vec<usize> {
        let (corner, middle) = match key {
            "lips_outer" => ([61, 291], 17),
            _ => ([78, 308], 14),
        };
        let vertices = &view_curves(level, View::Front)
            .into_iter()
            .find(|(k, _)| *k == key)
            .unwrap()
            .1
            .vertices;
        let at = |v: usize| vertices.iter().position(|&u| u == v).unwrap();
        let (a, b, m) = (at(corner[0]), at(corner[1]), at(middle));
        let n = vertices.len();
        let arc = |from: usize, to: usize| -> Vec<usize> {
            let mut out = Vec::new();
            let mut i = (from + 1) % n;
            while i != to {
                out.push(i);
                i = (i + 1) % n;
            }
            out
        };
        let one = arc(a, b);
        if one.contains(&m) { one } else { arc(b, a) }
    };
    let (outer, inner) = (lower("lips_outer"), lower("lips_inner"));
    let photo = &curves.get("lips_outer").unwrap().points;
    // Erased along a path a little outside the outer lower lip, so that the
    // inner lips keep their place; redrawn lower.
    let eraser: Vec<[f32; 2]> = outer.iter().map(|&i| moved(&fit, photo[i], [0.0, 3.0])).collect();
    erase_and_redraw(&mut s, View::Front, &eraser, |key, i, p| match key {
        "lips_outer" if outer.contains(&i) => drop(p),
        _ => p,
    });
    // Then the inner lower lip: erased along its middle, short of the
    // corners (a closed mouth's two inner lines are one, so the upper goes
    // with it and stays erased, free), redrawn lower.
    let photo_inner = &curves.get("lips_inner").unwrap().points;
    let middle: Vec<[f32; 2]> = inner
        .iter()
        .map(|&i| photo_inner[i])
        .filter(|p| ((p[0] - mid_x) / half).abs() < 0.7)
        .collect();
    erase_and_redraw(&mut s, View::Front, &middle, |key, i, p| match key {
        "lips_inner" if inner.contains(&i) => drop(p),
        _ => p,
    });
    let erased: Vec<&str> = s
        .sketch(View::Front)
        .curves()
        .into_iter()
        .filter(|c| !c.key.starts_with("lips_") && c.drawn.contains(&true))
        .map(|c| c.key)
        .collect();
    assert!(erased.is_empty(), "the edit touched {erased:?}");
    let mc = s.mesh().to_vec();
    println!("rig weights {:?}", s.expression());
    let after = read(&net, &fit, &mc);
    let chin = down_mm(&fit, &mc, CHIN) - down_mm(&fit, &m, CHIN);
    println!(
        "jawOpen {:.2} → {:.2}; chin {chin:.1} mm lower for a 12 mm opening",
        score(&before, "jawOpen"),
        score(&after, "jawOpen")
    );
    // The chin follows the drawn opening (without the expression's read: a
    // quarter of it or none).
    assert!(chin >= 0.6 * 12.0, "chin {chin} mm");
    // The model reads the mouth opened as much as it reads the rig's own jaw
    // opened to the same 12 mm at the lower lip's middle (set by an
    // expression edit): that is what a 12 mm opening is to this model, 0.25
    // on biden (0.5 takes 19 mm), below the 0.4.
    let (mut rigged, _) = open_with("biden.jpg", false);
    let lip_drop = |w: f32, s: &mut Session| {
        s.apply(&SessionEvent::Expression {
            scores: vec![(RigShape::JawOpen, w)],
        })
        .unwrap();
        down_mm(&fit, s.mesh(), LOWER_LIP_MIDDLE) - down_mm(&fit, &m, LOWER_LIP_MIDDLE)
    };
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    for _ in 0..12 {
        let w = 0.5 * (lo + hi);
        if lip_drop(w, &mut rigged) < 12.0 {
            lo = w
        } else {
            hi = w
        }
    }
    lip_drop(0.5 * (lo + hi), &mut rigged);
    let reference = score(&read(&net, &fit, rigged.mesh()), "jawOpen");
    println!(
        "the rig's jaw at {:.2} drops the lower lip 12 mm: read {reference:.2}",
        0.5 * (lo + hi)
    );
    assert!(
        score(&after, "jawOpen") >= reference - 0.05,
        "{after:?} against {reference}"
    );
    // The rig's jaw read from the drawing: about what the rig needs for 12
    // mm at the lip (0.31).
    assert!(
        weight(s.expression(), RigShape::JawOpen) >= 0.22,
        "{:?}",
        s.expression()
    );
    // Open enough that the picture's mouth is filled by default, where the
    // photo's was closed.
    let lips = |mesh: &[[f32; 3]]| inner_lips(s.topology(), mesh);
    let (closed, opened) = (opening_ratio(&lips(&m)), opening_ratio(&lips(&mc)));
    println!("opening ratio {closed:.3} → {opened:.3}");
    assert!(closed < CLOSED_RATIO && opened >= OPENED_RATIO, "{closed} → {opened}");
}

/// One brow redrawn higher towards its outer end, 12 mm there, none at the
/// inner end (biden.jpg): read as that side's brow raised, by the sketch's
/// read and by the model on M_c, the other brow left as it was.
#[test]
fn drawing_a_brow_higher_raises_that_brow() {
    let (mut s, net) = open("biden.jpg");
    let fit = s.fit().clone();
    let m = fit.mesh.vtx2xyz.clone();
    let before = read(&net, &fit, &m);
    // Along the face's x (the subject's right → left): the right brow's
    // outer end is its least.
    let x = fit.frame.rotation.col(0);
    let along = |p: [f32; 2]| p[0] * x.x + p[1] * x.y;
    let brow = s.curves(View::Front).get("right_eyebrow").unwrap().points.clone();
    let (lo, hi) = brow.iter().fold((f32::MAX, f32::MIN), |(lo, hi), &p| {
        (lo.min(along(p)), hi.max(along(p)))
    });
    let raise = |p: [f32; 2]| {
        let t = ((hi - along(p)) / (hi - lo)).clamp(0.0, 1.0);
        moved(&fit, p, [0.0, -12.0 * t])
    };
    // All but the inner end, which the stroke starts from.
    let eraser: Vec<[f32; 2]> = brow
        .iter()
        .copied()
        .filter(|&p| along(p) < hi - 0.1 * (hi - lo))
        .collect();
    erase_and_redraw(&mut s, View::Front, &eraser, |key, _, p| {
        if key == "right_eyebrow" { raise(p) } else { p }
    });
    let drawn: Vec<&str> = s
        .sketch(View::Front)
        .curves()
        .into_iter()
        .filter(|c| c.drawn.contains(&true))
        .map(|c| c.key)
        .collect();
    assert_eq!(drawn, ["right_eyebrow"]);
    println!("rig weights {:?}", s.expression());
    let after = read(&net, &fit, s.mesh());
    let [right, left] = ["browOuterUpRight", "browOuterUpLeft"].map(|n| (score(&before, n), score(&after, n)));
    println!(
        "browOuterUp right {:.2} → {:.2}, left {:.2} → {:.2}",
        right.0, right.1, left.0, left.1
    );
    assert!(
        weight(s.expression(), RigShape::BrowOuterUpRight) >= 0.3,
        "{:?}",
        s.expression()
    );
    assert!(
        weight(s.expression(), RigShape::BrowOuterUpLeft).abs() <= 0.1,
        "{:?}",
        s.expression()
    );
    assert!(right.1 >= 0.35, "right brow read {}", right.1);
    assert!(left.1 <= left.0 + 0.15, "left brow read {} (was {})", left.1, left.0);
}

/// Both brows redrawn higher towards their inner ends, 10 mm there, none at
/// the outer ends (biden.jpg): read as the rig's one inner rise of the two
/// (read only where both brows are drawn), and the model on M_c reads
/// browInnerUp.
#[test]
fn drawing_both_brows_higher_at_their_inner_ends_raises_the_inner_brows() {
    let (mut s, net) = open("biden.jpg");
    let fit = s.fit().clone();
    let before = read(&net, &fit, &fit.mesh.vtx2xyz);
    let x = fit.frame.rotation.col(0);
    let along = |p: [f32; 2]| p[0] * x.x + p[1] * x.y;
    // The face's x runs from the subject's right to left: the right brow's
    // inner end is its greatest, the left's its least.
    for (key, inner_high) in [("right_eyebrow", true), ("left_eyebrow", false)] {
        let brow = s.curves(View::Front).get(key).unwrap().points.clone();
        let (lo, hi) = brow.iter().fold((f32::MAX, f32::MIN), |(lo, hi), &p| {
            (lo.min(along(p)), hi.max(along(p)))
        });
        let inward = move |p: [f32; 2]| {
            let t = (along(p) - lo) / (hi - lo);
            (if inner_high { t } else { 1.0 - t }).clamp(0.0, 1.0)
        };
        // All but the outer end, which the stroke starts from.
        let eraser: Vec<[f32; 2]> = brow.iter().copied().filter(|&p| inward(p) > 0.1).collect();
        erase_and_redraw(&mut s, View::Front, &eraser, |k, _, p| {
            if k == key {
                moved(&fit, p, [0.0, -10.0 * inward(p)])
            } else {
                p
            }
        });
    }
    println!("rig weights {:?}", s.expression());
    let after = read(&net, &fit, s.mesh());
    let inner = (score(&before, "browInnerUp"), score(&after, "browInnerUp"));
    println!("browInnerUp {:.2} → {:.2}", inner.0, inner.1);
    assert!(
        weight(s.expression(), RigShape::BrowInnerUp) >= 0.3,
        "{:?}",
        s.expression()
    );
    for outer in [RigShape::BrowOuterUpLeft, RigShape::BrowOuterUpRight] {
        assert!(weight(s.expression(), outer) <= 0.2, "{:?}", s.expression());
    }
    assert!(inner.1 >= inner.0 + 0.35, "browInnerUp read {inner:?}");
}

/// The lips drawn forward in profile, 12 mm at their middle (biden.jpg): read
/// as a pucker (the side view shows the lips whole, so the rig's pucker,
/// which moves both corners in, is read there), and the model on M_c reads
/// the lips puckered. A profile drawn above the nose says nothing of the
/// expression.
#[test]
fn drawing_the_lips_forward_in_profile_puckers_them() {
    let (mut s, net) = open("biden.jpg");
    let fit = s.fit().clone();
    let before = read(&net, &fit, &fit.mesh.vtx2xyz);
    let profile = s.curves(View::Side).get("profile").unwrap().points.clone();
    let vertices = view_curves(&s.topology().refined, View::Side)[0].1.vertices.clone();
    let at = |v: usize| vertices.iter().position(|&u| u == v).unwrap();
    // The lips: from the upper lip's top (MediaPipe's 0) to the lower's
    // bottom (17), forward (the face's −z: the side view's −u) most at the
    // mouth.
    let (top, bottom) = (at(0), at(17));
    let (top, bottom) = (top.min(bottom), top.max(bottom));
    let mid = 0.5 * (top + bottom) as f32;
    let px_mm = fit.frame.scale;
    let forward = move |i: usize, p: [f32; 2]| {
        let t = (1.0 - ((i as f32 - mid) / (0.5 * (bottom - top) as f32 + 2.0)).powi(2)).max(0.0);
        [p[0] - 12.0 * px_mm * t, p[1]]
    };
    let eraser: Vec<[f32; 2]> = profile[top..=bottom].to_vec();
    erase_and_redraw(&mut s, View::Side, &eraser, |key, i, p| {
        if key == "profile" { forward(i, p) } else { p }
    });
    println!("rig weights {:?}", s.expression());
    let after = read(&net, &fit, s.mesh());
    let pucker = (score(&before, "mouthPucker"), score(&after, "mouthPucker"));
    println!("mouthPucker {:.2} → {:.2}", pucker.0, pucker.1);
    assert!(
        weight(s.expression(), RigShape::MouthPucker) >= 0.3,
        "{:?}",
        s.expression()
    );
    assert!(pucker.1 >= pucker.0 + 0.25, "pucker read {pucker:?}");

    // The nose drawn forward in profile: no expression read.
    let (mut s, _) = open("biden.jpg");
    let profile = s.curves(View::Side).get("profile").unwrap().points.clone();
    let tip = at(4);
    let nose = move |i: usize, p: [f32; 2]| {
        let t = (1.0 - ((i as f32 - tip as f32) / 6.0).powi(2)).max(0.0);
        [p[0] - 8.0 * px_mm * t, p[1]]
    };
    let eraser: Vec<[f32; 2]> = profile[tip - 4..=tip + 4].to_vec();
    erase_and_redraw(&mut s, View::Side, &eraser, |key, i, p| {
        if key == "profile" { nose(i, p) } else { p }
    });
    println!("nose forward: rig weights {:?}", s.expression());
    assert!(
        s.expression().iter().all(|&(_, w)| w.abs() < 0.05),
        "{:?}",
        s.expression()
    );
}

/// The corners of the lips drawn 5 mm up and 2 mm out (biden.jpg, no smile):
/// the model reads a smile on both sides, and the cheeks rise.
#[test]
fn drawing_the_corners_up_smiles_and_raises_the_cheeks() {
    let (mut s, net) = open("biden.jpg");
    let fit = s.fit().clone();
    let m = fit.mesh.vtx2xyz.clone();
    let before = read(&net, &fit, &m);
    let cs = corners(&s);
    let reach = 0.25 * Vec3::new(cs[1][0] - cs[0][0], cs[1][1] - cs[0][1], 0.0).length();
    for (side, c) in cs.into_iter().enumerate() {
        let out = if side == 0 { -2.0 } else { 2.0 };
        let fit = &fit;
        let lift = move |p: [f32; 2]| {
            let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt();
            let w = (1.0 - d / (2.0 * reach)).max(0.0);
            moved(fit, p, [out * w, -5.0 * w])
        };
        let eraser = [moved(fit, c, [-out, 0.0]), c, moved(fit, c, [out, 0.0])];
        erase_and_redraw(&mut s, View::Front, &eraser, |key, _, p| {
            if key.starts_with("lips") { lift(p) } else { p }
        });
    }
    let mc = s.mesh().to_vec();
    println!("rig weights {:?}", s.expression());
    let after = read(&net, &fit, &mc);
    // The cheeks: MediaPipe's vertices 205 and 425, a few cm out from the corners.
    let rise = [205, 425].map(|v| down_mm(&fit, &m, v) - down_mm(&fit, &mc, v));
    let smile = ["mouthSmileRight", "mouthSmileLeft"].map(|n| score(&after, n));
    println!(
        "smile {:.2}/{:.2} → {:.2}/{:.2}; cheeks {:.1}/{:.1} mm up",
        score(&before, "mouthSmileRight"),
        score(&before, "mouthSmileLeft"),
        smile[0],
        smile[1],
        rise[0],
        rise[1]
    );
    // Read as a smile on both sides by the sketch's read and by the model
    // (0.56/0.77), and the cheeks raised (1.4/1.6 mm: the rig's smile lifts
    // them; with the caricNet before, trained on the photos' faces as they
    // were, the mouth it widened pulled them 0.6 mm down).
    for shape in [RigShape::MouthSmileLeft, RigShape::MouthSmileRight] {
        assert!(weight(s.expression(), shape) >= 0.3, "{:?}", s.expression());
    }
    assert!(smile.iter().all(|&v| v >= 0.4), "{smile:?}");
    assert!(rise.iter().all(|&r| r >= 0.5), "cheeks {rise:?} mm up");
}

/// The smiling face (obama.jpg) exaggerated without its expression: a nose
/// drawn wider, or forward in profile, changes M⁰, the smile is put back on
/// it — read within 0.1 of the photo's, where exaggerating M itself would
/// exaggerate the smile.
#[test]
fn an_edit_elsewhere_keeps_the_photo_s_smile() {
    let (mut s, net) = open("obama.jpg");
    let fit = s.fit().clone();
    let before = read(&net, &fit, &fit.mesh.vtx2xyz);
    let nose = s.curves(View::Front).get("nose").unwrap().points.clone();
    let c = [
        nose.iter().map(|p| p[0]).sum::<f32>() / nose.len() as f32,
        nose.iter().map(|p| p[1]).sum::<f32>() / nose.len() as f32,
    ];
    let low: Vec<[f32; 2]> = nose.iter().copied().filter(|p| p[1] > c[1]).collect();
    erase_and_redraw(&mut s, View::Front, &low, |key, _, p| {
        if key == "nose" {
            [c[0] + 1.4 * (p[0] - c[0]), p[1]]
        } else {
            p
        }
    });
    let after = read(&net, &fit, s.mesh());
    // The nose drawn 12 mm forward in profile, its underside redrawn down to
    // the subnasale: once read as the lips forward, and the smile undone
    // (0.94 → 0.10).
    let (mut side, _) = open("obama.jpg");
    let script =
        caric_session::read(&caric_testkit::fixtures::tests_dir().join("scripts/obama_nose_forward.jsonl")).unwrap();
    assert!(side.replay(&script).refused.is_empty());
    let after_side = read(&net, &fit, side.mesh());
    for name in ["mouthSmileLeft", "mouthSmileRight", "jawOpen"] {
        let (a, b, c) = (score(&before, name), score(&after, name), score(&after_side, name));
        println!("{name}: {a:.2} → {b:.2} (the nose wider), {c:.2} (forward in profile)");
        assert!((a - b).abs() <= 0.1, "{name}: {a} → {b} (the nose wider)");
        assert!((a - c).abs() <= 0.1, "{name}: {a} → {c} (the nose forward in profile)");
    }
}

/// The sketch's read of the expression, measured on synthetic rig poses of
/// each fixture face: the front curves' mouth, eye and brow points where the
/// rig at known weights puts them, fitted back from the face at rest.
#[test]
fn the_rig_s_own_poses_are_read_back_from_their_curves() {
    use caric_stages::expression::{BOTH_BROWS_SHAPES, FaceExpression, SKETCHED_SHAPES};
    let poses: [&[(RigShape, f32)]; 8] = [
        &[(RigShape::EyeWideRight, 0.6)],
        &[(RigShape::JawOpen, 0.4)],
        &[(RigShape::MouthSmileLeft, 0.6), (RigShape::MouthSmileRight, 0.6)],
        &[(RigShape::JawOpen, 0.3), (RigShape::MouthSmileRight, 0.5)],
        &[(RigShape::BrowOuterUpLeft, 0.6)],
        &[(RigShape::BrowOuterUpRight, 0.5), (RigShape::EyeWideRight, 0.4)],
        &[(RigShape::BrowInnerUp, 0.6)],
        &[(RigShape::BrowInnerUp, 0.4), (RigShape::BrowOuterUpLeft, 0.4)],
    ];
    for photo in ["biden.jpg", "obama3.jpg"] {
        let img = read_photo(&fixture(photo), PhotoLimits::default()).unwrap();
        let mut sr = ShapeRec::new(ShapeRecOptions::default()).unwrap();
        let fit = sr.run(&img).unwrap().remove(0);
        let topology = sr.topology().clone();
        let e = FaceExpression::new(&topology, &fit, None).unwrap();
        let m: Vec<[f64; 3]> = fit.mesh.vtx2xyz.iter().map(|p| p.map(f64::from)).collect();
        for pose in poses {
            let drawn = e.posed_points(&topology, &m, pose);
            let got = e.fit_drawn(&topology, &[], &drawn, &m);
            // Every pose draws both brows, so the inner rise is read too.
            let worst = SKETCHED_SHAPES
                .iter()
                .chain(&BOTH_BROWS_SHAPES)
                .map(|&s| {
                    let want = pose.iter().find(|p| p.0 == s).map_or(0.0, |p| p.1);
                    (weight(&got, s) - want).abs()
                })
                .fold(0.0, f32::max);
            println!("{photo}: {pose:?} read as {got:?} (worst |Δ| {worst:.2})");
            assert!(worst <= 0.1, "{photo} {pose:?}: {got:?}");
        }
    }
}

/// An explicit expression edit (the session event scripts and sliders
/// send): biden.jpg's closed mouth set to jawOpen 0.6 reads 0.6 ± 0.15 and
/// drops the chin, one undo gives the photo's face back, redo the edit, no
/// scores the photo's expression again, and a score out of range is refused
/// and changes nothing. obama.jpg's smile set to 0 reads as gone.
#[test]
fn an_expression_edit_sets_what_the_model_reads_and_undoes_in_one_step() {
    let (mut s, net) = open_with("biden.jpg", false);
    let fit = s.fit().clone();
    let m = fit.mesh.vtx2xyz.clone();
    let open_jaw = SessionEvent::Expression {
        scores: vec![(RigShape::JawOpen, 0.6)],
    };
    s.apply(&open_jaw).unwrap();
    let opened = s.mesh().to_vec();
    let jaw = score(&read(&net, &fit, &opened), "jawOpen");
    let chin = down_mm(&fit, &opened, CHIN) - down_mm(&fit, &m, CHIN);
    println!("biden jawOpen set to 0.6: read {jaw:.2}, chin {chin:.1} mm lower");
    assert!((jaw - 0.6).abs() <= 0.15, "{jaw}");
    assert!(chin > 10.0, "chin {chin} mm");
    // Refused: out of range; nothing changes.
    let bad = SessionEvent::Expression {
        scores: vec![(RigShape::MouthSmileLeft, 1.5)],
    };
    assert!(s.apply(&bad).is_err());
    assert_eq!(s.mesh(), &opened[..]);
    s.apply(&SessionEvent::Undo).unwrap();
    let gap = |a: &[[f32; 3]], b: &[[f32; 3]]| {
        a.iter()
            .zip(b)
            .map(|(p, q)| Vec3::from(*p).distance(Vec3::from(*q)))
            .fold(0.0, f32::max)
    };
    assert!(gap(s.mesh(), &m) < 5e-3, "undone: {} px", gap(s.mesh(), &m));
    s.apply(&SessionEvent::Redo).unwrap();
    assert!(gap(s.mesh(), &opened) < 5e-3);
    s.apply(&SessionEvent::Expression { scores: vec![] }).unwrap();
    assert!(gap(s.mesh(), &m) < 5e-3, "reset: {} px", gap(s.mesh(), &m));

    let (mut s, net) = open_with("obama.jpg", false);
    let fit = s.fit().clone();
    let smiles = ["mouthSmileLeft", "mouthSmileRight"];
    let before = read(&net, &fit, s.mesh());
    s.apply(&SessionEvent::Expression {
        scores: vec![(RigShape::MouthSmileLeft, 0.0), (RigShape::MouthSmileRight, 0.0)],
    })
    .unwrap();
    let after = read(&net, &fit, s.mesh());
    for name in smiles {
        println!(
            "obama {name} set to 0: {:.2} → {:.2}",
            score(&before, name),
            score(&after, name)
        );
        assert!(score(&after, name) <= 0.3, "{name}: {after:?}");
    }
}

/// caricRecon's one-solve expression against the full deformation transfer
/// (M⁰ exaggerated, then Sumner's transfer in a second solve) on the
/// smiling face under the extreme script's λ: the gap grows with λ's
/// distance from 1 (first order), up to about 2 mm per unit at the worst
/// vertex (1.0 mm for λ in 0.7–1.5 with the caricNet before, 0.8 mm for
/// 0.84–1.92 with today's, 1.8 mm with one of its training epochs; 0.25 mm
/// on average), where the edit itself moves the face by centimetres.
#[test]
fn the_one_solve_expression_is_the_full_transfer_s_to_first_order() {
    use caric_stages::caric_recon::{CaricRecon, Released};
    use caric_stages::expression::FaceExpression;
    use caric_stages::sketch::view_vertices;
    let (mut s, net) = open("obama.jpg");
    let script =
        caric_session::read(&caric_testkit::fixtures::tests_dir().join("scripts/obama_extreme.jsonl")).unwrap();
    assert!(s.replay(&script).refused.is_empty());
    let lambda = s.lambda().to_vec();
    let (lo, hi) = lambda
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &l| (a.min(l), b.max(l)));
    let topology = s.topology().clone();
    let fit = s.fit().clone();
    let e = FaceExpression::new(&topology, &fit, Some(&net)).unwrap();
    let m: Vec<[f64; 3]> = fit.mesh.vtx2xyz.iter().map(|p| p.map(f64::from)).collect();
    let neutral: Vec<[f32; 3]> = e
        .face_at(&topology, &m, e.take_off())
        .iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    let level = &topology.refined;
    let recon = CaricRecon::new(
        &topology,
        &neutral,
        &fit.frame,
        &view_vertices(level, View::Front),
        &view_vertices(level, View::Side),
    )
    .unwrap();
    let full = recon
        .restore(&recon.exaggerate(&lambda).unwrap(), &recon.gradients(&m), &m)
        .unwrap();
    let one = recon
        .exaggerate_expressed(&lambda, &recon.expression_target(&m), Released::NONE)
        .unwrap();
    let gap = full
        .iter()
        .zip(&one)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    let mm = f64::from(fit.frame.scale);
    println!(
        "λ in [{lo:.2}, {hi:.2}]: one solve within {gap:.2} px ({:.2} mm) of the full transfer",
        gap / mm
    );
    let reach = (hi - 1.0).max(1.0 - lo);
    assert!(gap / mm < 2.5 * reach, "{gap} px for λ in [{lo}, {hi}]");
}

/// "auto" on the smiling face exaggerates the identity (M⁰'s difference
/// from the average), not the smile: the smile of M_c reads within 0.15 of
/// the photo's.
#[test]
fn auto_exaggerates_the_neutral_face_and_keeps_the_smile() {
    let (mut s, net) = open("obama.jpg");
    let fit = s.fit().clone();
    let before = read(&net, &fit, &fit.mesh.vtx2xyz);
    s.apply(&SessionEvent::Auto { strength: 1.0 }).unwrap();
    let after = read(&net, &fit, s.mesh());
    println!("auto: rig weights {:?}", s.expression());
    for name in ["mouthSmileLeft", "mouthSmileRight", "jawOpen"] {
        let (a, b) = (score(&before, name), score(&after, name));
        println!("{name}: {a:.2} → {b:.2}");
        assert!((a - b).abs() <= 0.15, "{name}: {a} → {b}");
    }
}
