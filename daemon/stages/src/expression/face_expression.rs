//! A session's expression (§4.3): the rig on the photo's face M, the
//! weights that take the photo's expression off it (M⁰, the face caricRecon
//! exaggerates), and the expression the caricature is given back — the
//! photo's, or changed by an explicit edit and by the sketch's lips and
//! eyes ([`FaceExpression::fit_drawn`]).
//!
//! Weights are the rig's, on M: 0 everywhere is the photo's expression
//! itself, the take-off weights are M⁰.

use glam::Vec3;

use crate::expression::rig::MAX_TAKE_OFF;
use crate::expression::{BlendshapeNet, ExpressionRig, NeutralError, RigError, RigShape, neutral_face};
use crate::face_topology::{CurveName, FaceTopology};
use crate::shape_rec::{FaceFit, FaceFrame, NUM_IRIS_POINTS};
use crate::sketch::{SideView, View, view_curves};

/// Rig weights, one per shape at most (a shape not listed: 0).
pub type RigWeights = Vec<(RigShape, f32)>;

/// A drawn curve point: mesh vertex `vtx` drawn at `target` (`view`'s
/// pixels), where the drawn curve's unit normal is `normal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawnPoint {
    pub view: View,
    pub vtx: usize,
    pub target: [f64; 2],
    pub normal: [f64; 2],
}

/// The front curves whose drawn points say the expression.
pub const EXPRESSION_CURVES: [&str; 6] = [
    "lips_outer",
    "lips_inner",
    "right_eye",
    "left_eye",
    "right_eyebrow",
    "left_eyebrow",
];

/// The shapes the front sketch is read as: one jaw, and each side's own.
/// The rig's pucker and brow inner-up move both sides as one, so a side
/// drawn alone (one corner in, one brow up) would move the other side the
/// user did not draw: the brows' inner rise is read only where both brows
/// are drawn ([`BOTH_BROWS_SHAPES`]), the pucker only in profile
/// ([`SIDE_SHAPES`]). The mouth's stretch is left out: drawn, a corner out
/// reads as much as a smile.
pub const SKETCHED_SHAPES: [RigShape; 9] = [
    RigShape::JawOpen,
    RigShape::MouthSmileLeft,
    RigShape::MouthSmileRight,
    RigShape::EyeBlinkLeft,
    RigShape::EyeBlinkRight,
    RigShape::EyeWideLeft,
    RigShape::EyeWideRight,
    RigShape::BrowOuterUpLeft,
    RigShape::BrowOuterUpRight,
];

/// The shapes the front sketch is read as too where both brows are drawn:
/// the rig's one inner rise of the two.
pub const BOTH_BROWS_SHAPES: [RigShape; 1] = [RigShape::BrowInnerUp];

/// The shapes the side view's profile is read as, where it runs over the
/// lips and chin ([`on_the_lips_or_below`]): the lips forward (a pucker,
/// which the profile shows whole) and the jaw.
pub const SIDE_SHAPES: [RigShape; 2] = [RigShape::JawOpen, RigShape::MouthPucker];

/// Whether `view`'s drawn points say how much of `shape` there is.
fn reads(view: View, shape: RigShape) -> bool {
    match view {
        View::Front => SKETCHED_SHAPES.contains(&shape) || BOTH_BROWS_SHAPES.contains(&shape),
        View::Side => SIDE_SHAPES.contains(&shape),
    }
}

/// How much a weight's change costs in the sketch fit, as this many mm of
/// miss at every drawn point: small moves of the drawing (a lip redrawn a
/// fraction of a millimetre off) do not read as expression, and shapes that
/// move the same points alike (a blink and an eye widened) do not trade
/// off wildly.
const PRIOR_MM: f64 = 0.3;
/// Gauss–Newton rounds of the fit (the jaw's rotation and the shapes'
/// amplitude curves are not linear in the weights), and the secant step.
const FIT_ROUNDS: usize = 6;
const SECANT: f32 = 0.05;

/// Whether vertex `vtx` of `fit`'s mesh lies on the lips or below them
/// (not above the upper lip's top, MediaPipe's vertex 0, along the face's
/// y): where the side view's profile says the expression. Above it a drawn
/// profile is the nose's and forehead's shape: a nose drawn forward
/// (`tests/scripts/obama_nose_forward.jsonl`) redraws the nose's underside
/// down to the subnasale, which, read as the lips forward, undid obama.jpg's
/// smile (read 0.94 → 0.10).
pub fn on_the_lips_or_below(fit: &FaceFit, vtx: usize) -> bool {
    // The refined mesh keeps the base vertices first.
    let y = |v: usize| fit.frame.to_canonical(Vec3::from(fit.mesh.vtx2xyz[v])).y;
    y(vtx) >= y(0)
}

pub struct FaceExpression {
    rig: ExpressionRig,
    frame: FaceFrame,
    take_off: RigWeights,
    /// `#468×3` photo px: the rig's move of the base vertices at `take_off`
    /// (M⁰ − M), made once: every stroke's sketch is measured from M⁰.
    take_off_move: Vec<[f32; 3]>,
}

impl FaceExpression {
    /// The expression of `fit`: with the blendshape model, M⁰ is the photo's
    /// expression taken off ([`neutral_face`]); without it (or for a fit
    /// without irises, which the model needs), M⁰ is M and only edits change
    /// the expression.
    pub fn new(topology: &FaceTopology, fit: &FaceFit, net: Option<&BlendshapeNet>) -> Result<Self, NeutralError> {
        let canon =
            |v: &[[f32; 3]]| -> Vec<Vec3> { v.iter().map(|&p| fit.frame.to_canonical(Vec3::from(p))).collect() };
        let rig = ExpressionRig::new(topology, &canon(&fit.landmarks.vtx2xyz))?;
        let take_off = match net {
            Some(net) if fit.landmarks.irises.len() == NUM_IRIS_POINTS => {
                neutral_face(&rig, &canon(&fit.landmarks.irises), &fit.frame, net)?.weights
            }
            _ => Vec::new(),
        };
        Ok(Self::with_take_off(rig, fit.frame, take_off))
    }

    /// The rig on a face taken as neutral (`vtx2xyz: #468×3` photo px in
    /// `frame`): no take-off, so weights are the whole expression. For faces
    /// made neutral already, as caricNet's training faces.
    pub fn on_neutral(topology: &FaceTopology, vtx2xyz: &[[f32; 3]], frame: FaceFrame) -> Result<Self, RigError> {
        let canon: Vec<Vec3> = vtx2xyz.iter().map(|&p| frame.to_canonical(Vec3::from(p))).collect();
        Ok(Self::with_take_off(
            ExpressionRig::new(topology, &canon)?,
            frame,
            Vec::new(),
        ))
    }

    fn with_take_off(rig: ExpressionRig, frame: FaceFrame, take_off: RigWeights) -> Self {
        let mut out = Self {
            rig,
            frame,
            take_off,
            take_off_move: Vec::new(),
        };
        out.take_off_move = out.base_displacement(&out.take_off);
        out
    }

    /// The weights of M⁰ (each ≤ 0).
    pub fn take_off(&self) -> &[(RigShape, f32)] {
        &self.take_off
    }

    /// The rig weights that give the face about `scores` (the blendshape
    /// model's reading wanted, per shape, from 0): M⁰'s weight plus the
    /// score — the rig is sized so that a shape at `w` on a neutral face
    /// reads about `w`. Shapes not named keep the photo's.
    pub fn weights_for(&self, scores: &[(RigShape, f32)]) -> RigWeights {
        let mut out: RigWeights = Vec::new();
        for &(shape, score) in scores {
            let base = weight(&self.take_off, shape);
            set(&mut out, shape, (base + score).clamp(-MAX_TAKE_OFF, 1.0));
        }
        out
    }

    /// `#V×3` photo px: the skirted mesh's move from M at rig `weights`.
    pub fn displacement(&self, topology: &FaceTopology, weights: &[(RigShape, f32)]) -> Vec<[f64; 3]> {
        refined(topology, &self.base_displacement(weights))
    }

    /// `#V×3` photo px: the move from M⁰ to the face at rig `weights`.
    pub fn from_neutral(&self, topology: &FaceTopology, weights: &[(RigShape, f32)]) -> Vec<[f64; 3]> {
        let base: Vec<[f32; 3]> = self
            .base_displacement(weights)
            .iter()
            .zip(&self.take_off_move)
            .map(|(a, b)| std::array::from_fn(|k| a[k] - b[k]))
            .collect();
        refined(topology, &base)
    }

    /// `mesh: #V×3` (M, photo px) moved by the rig at `weights`; M⁰ at
    /// [`FaceExpression::take_off`]'s.
    pub fn face_at(&self, topology: &FaceTopology, mesh: &[[f64; 3]], weights: &[(RigShape, f32)]) -> Vec<[f64; 3]> {
        let d = self.displacement(topology, weights);
        mesh.iter()
            .zip(&d)
            .map(|(p, q)| [p[0] + q[0], p[1] + q[1], p[2] + q[2]])
            .collect()
    }

    /// `#468×3` photo px, the rig's move of the base vertices.
    fn base_displacement(&self, weights: &[(RigShape, f32)]) -> Vec<[f32; 3]> {
        self.rig
            .displacement(weights)
            .iter()
            .map(|&d| (self.frame.rotation * (d * self.frame.scale)).to_array())
            .collect()
    }

    /// The weights the sketch asks for: `start`'s, its [`SKETCHED_SHAPES`]
    /// (where the profile is drawn, [`SIDE_SHAPES`]; where both brows are,
    /// [`BOTH_BROWS_SHAPES`]) changed so that the
    /// rig's move of the `drawn` points (of [`EXPRESSION_CURVES`], and of the
    /// profile over the lips and chin), each seen in its view, from where `now:
    /// #V×3` has them at `start` best meets the
    /// drawn curves — across them, along their normals: where a point lies
    /// along its curve is the stroke's spacing, not a shape (a lip drawn
    /// longer spreads its points out, which is not a smile) — a change of
    /// weight costing [`PRIOR_MM`] at every point (damped least squares, a
    /// few Gauss–Newton rounds, weights kept in the rig's range). No drawn
    /// point: `start` itself.
    pub fn fit_drawn(
        &self,
        topology: &FaceTopology,
        start: &[(RigShape, f32)],
        drawn: &[DrawnPoint],
        now: &[[f64; 3]],
    ) -> RigWeights {
        let mut w: RigWeights = start.to_vec();
        if drawn.is_empty() {
            return w;
        }
        let rows: Vec<(&[usize], &[f32])> = drawn.iter().map(|t| topology.subdivision.smooth.row(t.vtx)).collect();
        let side = SideView { frame: self.frame };
        // A move (photo px) in `view`'s pixels.
        let in_view = |view: View, d: Vec3| -> [f64; 2] {
            let q = match view {
                View::Front => d.truncate(),
                View::Side => side.project_move(d),
            };
            [f64::from(q.x), f64::from(q.y)]
        };
        // The drawn vertices' rig move at `w` across their curves (px).
        let moved = |w: &[(RigShape, f32)]| -> Vec<f64> {
            let base = self.base_displacement(w);
            rows.iter()
                .zip(drawn)
                .map(|((cols, vals), t)| {
                    let mut d = Vec3::ZERO;
                    for (&c, &a) in cols.iter().zip(*vals) {
                        d += a * Vec3::from(base[c]);
                    }
                    let d = in_view(t.view, d);
                    d[0] * t.normal[0] + d[1] * t.normal[1]
                })
                .collect()
        };
        // What is to go at each drawn point from `start`, across its curve.
        let to_go: Vec<f64> = drawn
            .iter()
            .map(|t| {
                let p = now[t.vtx];
                let p = match t.view {
                    View::Front => [p[0], p[1]],
                    View::Side => {
                        let q = side.project(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32));
                        [f64::from(q.x), f64::from(q.y)]
                    }
                };
                (t.target[0] - p[0]) * t.normal[0] + (t.target[1] - p[1]) * t.normal[1]
            })
            .collect();
        let at_start = moved(start);
        let mut shapes = SKETCHED_SHAPES.to_vec();
        let on = |curve: CurveName| {
            let vertices = &topology.refined.curve(curve).vertices;
            drawn.iter().any(|t| t.view == View::Front && vertices.contains(&t.vtx))
        };
        if on(CurveName::RightEyebrow) && on(CurveName::LeftEyebrow) {
            shapes.extend(BOTH_BROWS_SHAPES);
        }
        if drawn.iter().any(|t| t.view == View::Side) {
            shapes.extend(SIDE_SHAPES.iter().filter(|s| !SKETCHED_SHAPES.contains(s)));
        }
        let n = shapes.len();
        let prior = (PRIOR_MM * f64::from(self.frame.scale)).powi(2) * drawn.len() as f64;
        for _ in 0..FIT_ROUNDS {
            let here = moved(&w);
            let r: Vec<f64> = to_go
                .iter()
                .zip(&here)
                .zip(&at_start)
                .map(|((g, h), s)| g - (h - s))
                .collect();
            // J: each shape's move per unit weight (a secant towards the
            // rig's range, so a shape at its bound still has a slope), at
            // the points of the views that read it: in profile a smile
            // undone looks like a pucker, so the profile reads only its own.
            let jac: Vec<Vec<f64>> = shapes
                .iter()
                .map(|&s| {
                    let now_w = weight(&w, s);
                    let step = if now_w + SECANT > 1.0 { -SECANT } else { SECANT };
                    let mut ws = w.clone();
                    set(&mut ws, s, now_w + step);
                    moved(&ws)
                        .iter()
                        .zip(&here)
                        .zip(drawn)
                        .map(|((a, b), t)| match reads(t.view, s) {
                            true => (a - b) / f64::from(step),
                            false => 0.0,
                        })
                        .collect()
                })
                .collect();
            // (JᵀJ + prior·I)·Δ = Jᵀr − prior·(w − start), the prior on the
            // change from `start`.
            let mut a = vec![vec![0.0f64; n]; n];
            let mut b = vec![0.0f64; n];
            for i in 0..n {
                for j in 0..n {
                    a[i][j] = jac[i].iter().zip(&jac[j]).map(|(p, q)| p * q).sum();
                }
                a[i][i] += prior;
                let off = f64::from(weight(&w, shapes[i]) - weight(start, shapes[i]));
                b[i] = jac[i].iter().zip(&r).map(|(p, q)| p * q).sum::<f64>() - prior * off;
            }
            let Some(delta) = solve_spd(a, b) else { break };
            for (&s, d) in shapes.iter().zip(delta) {
                let v = (weight(&w, s) + d as f32).clamp(-MAX_TAKE_OFF, 1.0);
                set(&mut w, s, v);
            }
        }
        w.retain(|&(s, v)| v != 0.0 || weight(start, s) != 0.0);
        w
    }
}

impl FaceExpression {
    /// The [`EXPRESSION_CURVES`] of `mesh: #V×3` moved by the rig at
    /// `weights`, as drawn points: what a sketch of that expression draws
    /// (to measure the read on the rig's own poses).
    pub fn posed_points(
        &self,
        topology: &FaceTopology,
        mesh: &[[f64; 3]],
        weights: &[(RigShape, f32)],
    ) -> Vec<DrawnPoint> {
        let d = self.displacement(topology, weights);
        let mut out = Vec::new();
        for (key, c) in view_curves(&topology.refined, View::Front) {
            if !EXPRESSION_CURVES.contains(&key) {
                continue;
            }
            let pts: Vec<[f32; 2]> = c
                .vertices
                .iter()
                .map(|&v| [(mesh[v][0] + d[v][0]) as f32, (mesh[v][1] + d[v][1]) as f32])
                .collect();
            out.extend((0..pts.len()).map(|i| DrawnPoint {
                view: View::Front,
                vtx: c.vertices[i],
                target: pts[i].map(f64::from),
                normal: curve_normal(&pts, c.closed, i),
            }));
        }
        out
    }
}

/// The unit normal of the polyline `points` at point `i` (across the chord
/// of its neighbours); zero where they coincide.
pub fn curve_normal(points: &[[f32; 2]], closed: bool, i: usize) -> [f64; 2] {
    let n = points.len();
    let (a, b) = match closed {
        true => ((i + n - 1) % n, (i + 1) % n),
        false => (i.saturating_sub(1), (i + 1).min(n - 1)),
    };
    let t = [
        f64::from(points[b][0] - points[a][0]),
        f64::from(points[b][1] - points[a][1]),
    ];
    let len = t[0].hypot(t[1]);
    if len > 0.0 { [-t[1] / len, t[0] / len] } else { [0.0; 2] }
}

/// The weight of `shape` in `w` (0 if absent).
pub fn weight(w: &[(RigShape, f32)], shape: RigShape) -> f32 {
    w.iter().find(|(s, _)| *s == shape).map_or(0.0, |p| p.1)
}

fn set(w: &mut RigWeights, shape: RigShape, value: f32) {
    match w.iter_mut().find(|(s, _)| *s == shape) {
        Some(p) => p.1 = value,
        None => w.push((shape, value)),
    }
}

/// Solves the small symmetric positive definite `a·x = b` (Cholesky);
/// `None` if it is not.
fn solve_spd(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for j in 0..n {
        let d = a[j][j] - (0..j).map(|k| a[j][k] * a[j][k]).sum::<f64>();
        if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        a[j][j] = d.sqrt();
        for i in j + 1..n {
            a[i][j] = (a[i][j] - (0..j).map(|k| a[i][k] * a[j][k]).sum::<f64>()) / a[j][j];
        }
    }
    for i in 0..n {
        b[i] = (b[i] - (0..i).map(|k| a[i][k] * b[k]).sum::<f64>()) / a[i][i];
    }
    for i in (0..n).rev() {
        b[i] = (b[i] - (i + 1..n).map(|k| a[k][i] * b[k]).sum::<f64>()) / a[i][i];
    }
    Some(b)
}

/// `base: #468×3` moves of the base vertices as the skirted refined mesh's
/// (`#V×3`): by the subdivision's rows, each ring vertex as the silhouette
/// vertex it extends.
fn refined(topology: &FaceTopology, base: &[[f32; 3]]) -> Vec<[f64; 3]> {
    let mut fine: Vec<[f64; 3]> = topology
        .subdivision
        .smooth
        .apply(base)
        .into_iter()
        .map(|d| d.map(f64::from))
        .collect();
    let ring: Vec<[f64; 3]> = topology.skirt.ring2vtx.iter().map(|&v| fine[v]).collect();
    fine.extend(ring);
    fine
}
