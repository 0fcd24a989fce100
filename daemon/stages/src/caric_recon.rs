//! caricRecon (§4.2–4.3, Table 1): the caricature mesh M_c from M0, a
//! per-vertex scaling λ of its Laplacian coordinates, and the sketch's
//! handles.
//!
//! M0 is the neutral face M⁰ (the photo's expression taken off, see
//! [`crate::expression`]).
//!
//! 1. Exaggeration: `M⁰_c = argmin ‖L x − λ⊙δ0‖²` with the anchor ring
//!    fixed, where L is the cotangent Laplacian of M0 and δ0 = L·M0; λ = 1
//!    gives M0 back. The mouth's and eyes' rims keep their gaps across the
//!    opening as the face the solve starts from has them ([`Opening`]),
//!    unless the sketch draws that opening ([`Released`]: the same
//!    factorization, [`MinQuadWithPairs`]).
//! 2. The expression put back: deformation transfer (Sumner & Popović
//!    2004) of M⁰ → M^e (the photo's face, or its expression changed) onto
//!    M⁰_c, `M^e_c = argmin ‖L x − δ_e‖²` with δ_e the Laplacian
//!    coordinates of M⁰_c's triangles deformed as M⁰'s are
//!    ([`DeformationTransfer`]) and the ring where M^e has it: λ = 1 gives
//!    M^e back ([`CaricRecon::restore`], a second solve). The session
//!    takes its first-order form in the exaggeration's one solve instead
//!    ([`CaricRecon::exaggerate_expressed`]): `δ_e = L·M^e + S̄⊙((λ − 1)⊙δ0)`,
//!    the exaggeration's change of M0's coordinates turned as the
//!    expression turns each vertex's triangles (S̄, their mean gradient):
//!    also M^e at λ = 1, and within about a millimetre of the full transfer
//!    under the extreme script's λ (`tests/expression_edit.rs`).
//! 3. Handle-based deformation (as in DeepSketch2Face): `M_c = argmin
//!    ‖L x − L·M^e_c‖²` with the ring and the current view's curve vertices
//!    fixed where the sketch puts them (hard constraints, so the mesh matches
//!    the drawn lines exactly), the other coordinates left as M^e_c has them.
//!    Front view: photo x and y of the curve vertices; side view: the face's
//!    own z and y (the side view's u and v).
//!
//! L is fixed per photo, so every system is factorized once
//! ([`CaricRecon::new`]) and each stroke costs back-substitutions only.

use caric_geometry::{
    DeformationTransfer, Gradients, MinQuadWithFixed, MinQuadWithPairs, bilaplacian, cotmatrix, laplacian_coordinates,
};
use faer::sparse::SparseColMat;
use glam::{DMat3, DVec3};

use crate::face_topology::{CurveName, FaceTopology};
use crate::shape_rec::FaceFrame;
use crate::sketch::View;

#[derive(Debug, thiserror::Error)]
pub enum CaricReconError {
    #[error("caricRecon: {0}")]
    Solve(#[from] caric_geometry::SolveError),
    #[error("caricRecon: λ has {got} values, the mesh {expected} vertices")]
    LambdaLength { got: usize, expected: usize },
    #[error("caricRecon: λ[{0}] = {1} is not a finite positive scale")]
    BadLambda(usize, f64),
    #[error("caricRecon: cannot form LᵀL (out of memory)")]
    OutOfMemory,
}

/// A handle target: mesh vertex `vtx` goes to `target` in a view's pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexTarget {
    pub vtx: usize,
    pub target: [f64; 2],
}

/// What an expression asks of an exaggeration
/// ([`CaricRecon::expression_target`]).
pub struct ExpressionTarget {
    /// `#V`: each vertex's mean deformation gradient, M0 → M^e.
    frames: Gradients,
    /// `#V×3`: L·M^e.
    delta: Vec<[f64; 3]>,
    /// M^e's ring.
    ring_xyz: Vec<[f64; 3]>,
    /// M^e's gaps across the openings' seams: the expression's mouth and
    /// eye openings.
    seam_gaps: Vec<[f64; 3]>,
}

/// The face's openings. λ scales their rims' Laplacian coordinates like any
/// other's, and caricNet's λ around them parted closed lips and shut eyes
/// (a nose drawn forward in the side view opened biden.jpg's mouth 10 px
/// and all but shut obama3.jpg's right eye, 8.2 → 0.9 px): how far an
/// opening is open is the expression's, not the caricature's, so the
/// exaggeration holds each rim's seam as the face it starts from has it
/// (a weighted term, nearly a hard constraint), unless the sketch edits that
/// opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Opening {
    Mouth,
    RightEye,
    LeftEye,
}

impl Opening {
    pub const ALL: [Opening; 3] = [Opening::Mouth, Opening::RightEye, Opening::LeftEye];

    /// The loop round the opening.
    pub fn rim(self) -> CurveName {
        match self {
            Opening::Mouth => CurveName::LipsInner,
            Opening::RightEye => CurveName::RightEye,
            Opening::LeftEye => CurveName::LeftEye,
        }
    }

    /// The curves whose drawing shapes the opening (the drawing, not the
    /// expression, then opens or closes it).
    pub fn drawn_by(self) -> &'static [CurveName] {
        match self {
            Opening::Mouth => &[CurveName::LipsInner, CurveName::LipsOuter],
            Opening::RightEye => &[CurveName::RightEye],
            Opening::LeftEye => &[CurveName::LeftEye],
        }
    }
}

/// The openings whose seams an exaggeration releases, in
/// [`Opening::ALL`]'s order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Released(pub [bool; 3]);

impl Released {
    /// Every seam held.
    pub const NONE: Released = Released([false; 3]);
    /// Every seam released: the exaggeration of M0's Laplacian
    /// coordinates alone.
    pub const ALL: Released = Released([true; 3]);
}

/// The factorized systems of one fitted face.
pub struct CaricRecon {
    l: SparseColMat<usize, f64>,
    /// `#V×3`, δ0 = L·M0.
    delta0: Vec<[f64; 3]>,
    /// `#P×3`: M0's gap across each of the openings' seam pairs
    /// (`exaggerate`'s, first − second).
    seam_gaps0: Vec<[f64; 3]>,
    /// Ring vertices and their (fixed) positions, photo frame.
    ring: Vec<usize>,
    ring_xyz: Vec<[f64; 3]>,
    /// The exaggeration's solve, the openings' seams (pairs of rim vertices
    /// facing each other across an opening, in [`Opening::ALL`]'s order)
    /// held or released.
    exaggerate: MinQuadWithPairs,
    transfer: DeformationTransfer,
    /// Per view: the curve vertices it constrains, and the solve with the
    /// ring and those vertices known (ring first).
    front: ViewSolve,
    side: ViewSolve,
    /// Photo frame → the face's own axes (rotation only) and back.
    rotation: DMat3,
    centre: DVec3,
}

struct ViewSolve {
    handles: Vec<usize>,
    solve: MinQuadWithFixed,
}

impl CaricRecon {
    /// Precomputes for M0 = `vtx2xyz: #V×3` (the skirted mesh, photo
    /// pixels), with `front_handles` / `side_handles` the vertices each
    /// view's curves run through.
    pub fn new(
        topology: &FaceTopology,
        vtx2xyz: &[[f32; 3]],
        frame: &FaceFrame,
        front_handles: &[usize],
        side_handles: &[usize],
    ) -> Result<Self, CaricReconError> {
        let x0: Vec<[f64; 3]> = vtx2xyz.iter().map(|p| p.map(f64::from)).collect();
        let tri2vtx = topology.skirted_tri2vtx();
        let l = cotmatrix(&x0, &tri2vtx);
        let delta0 = laplacian_coordinates(&l, &x0);
        let a = bilaplacian(&l).ok_or(CaricReconError::OutOfMemory)?;
        let n = topology.refined.num_vertices();
        let across = frame.rotation.x_axis.as_dvec3();
        let seams = Opening::ALL.map(|o| rim_seam(&topology.refined.curve(o.rim()).vertices, &x0, across));
        let ring: Vec<usize> = (n..topology.num_skirted_vertices()).collect();
        let ring_xyz = ring.iter().map(|&v| x0[v]).collect();
        let exaggerate = MinQuadWithPairs::precompute(&a, &ring, &seams, SEAM_WEIGHT)?;
        let view = |handles: &[usize]| -> Result<ViewSolve, CaricReconError> {
            let mut handles = handles.to_vec();
            handles.sort_unstable();
            handles.dedup();
            handles.retain(|&v| v < n);
            let known: Vec<usize> = ring.iter().chain(&handles).copied().collect();
            Ok(ViewSolve {
                solve: MinQuadWithFixed::precompute(&a, &known)?,
                handles,
            })
        };
        Ok(Self {
            seam_gaps0: seam_gaps(&exaggerate, &x0),
            exaggerate,
            transfer: DeformationTransfer::new(&x0, &tri2vtx),
            front: view(front_handles)?,
            side: view(side_handles)?,
            l,
            delta0,
            ring,
            ring_xyz,
            rotation: frame.rotation.as_dmat3(),
            centre: frame.translation.as_dvec3(),
        })
    }

    pub fn num_vertices(&self) -> usize {
        self.delta0.len()
    }

    /// How many vertex pairs the openings' seams hold.
    pub fn num_seam_pairs(&self) -> usize {
        self.exaggerate.num_pairs()
    }

    /// `M⁰_c` for `lambda: #V` (ring entries ignored): the Laplacian
    /// coordinates of M0 scaled per vertex, anchors fixed.
    pub fn exaggerate(&self, lambda: &[f64]) -> Result<Vec<[f64; 3]>, CaricReconError> {
        self.exaggerate_with(lambda, Released::NONE)
    }

    /// [`CaricRecon::exaggerate`], the seams of the `released` openings
    /// left free.
    pub fn exaggerate_with(&self, lambda: &[f64], released: Released) -> Result<Vec<[f64; 3]>, CaricReconError> {
        self.check_lambda(lambda)?;
        let scaled: Vec<[f64; 3]> = self.delta0.iter().zip(lambda).map(|(d, &s)| d.map(|c| c * s)).collect();
        self.meet_coordinates(&scaled, &self.ring_xyz, &self.seam_gaps0, released)
    }

    fn check_lambda(&self, lambda: &[f64]) -> Result<(), CaricReconError> {
        if lambda.len() != self.num_vertices() {
            return Err(CaricReconError::LambdaLength {
                got: lambda.len(),
                expected: self.num_vertices(),
            });
        }
        if let Some((i, &v)) = lambda.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
            return Err(CaricReconError::BadLambda(i, v));
        }
        Ok(())
    }

    /// The deformation gradients of M0 → `me: #V×3` (the face with its
    /// expression), for [`CaricRecon::restore`].
    pub fn gradients(&self, me: &[[f64; 3]]) -> Gradients {
        self.transfer.gradients(me)
    }

    /// What the face `me: #V×3` (M0 with an expression) asks of
    /// [`CaricRecon::exaggerate_expressed`].
    pub fn expression_target(&self, me: &[[f64; 3]]) -> ExpressionTarget {
        let gradients = self.transfer.gradients(me);
        ExpressionTarget {
            frames: self.transfer.vertex_gradients(&gradients, me.len()),
            delta: laplacian_coordinates(&self.l, me),
            ring_xyz: self.ring.iter().map(|&v| me[v]).collect(),
            seam_gaps: seam_gaps(&self.exaggerate, me),
        }
    }

    /// `M^e_c` in one solve: M0's Laplacian coordinates scaled by `lambda:
    /// #V` with the expression `target` put back to first order (see the
    /// module docs); `target`'s face itself at λ = 1.
    pub fn exaggerate_expressed(
        &self,
        lambda: &[f64],
        target: &ExpressionTarget,
        released: Released,
    ) -> Result<Vec<[f64; 3]>, CaricReconError> {
        self.check_lambda(lambda)?;
        let delta: Vec<[f64; 3]> = (0..lambda.len())
            .map(|i| {
                let (s, d, e) = (&target.frames[i], self.delta0[i], target.delta[i]);
                let grow = d.map(|c| c * (lambda[i] - 1.0));
                std::array::from_fn(|r| e[r] + s[r][0] * grow[0] + s[r][1] * grow[1] + s[r][2] * grow[2])
            })
            .collect();
        self.meet_coordinates(&delta, &target.ring_xyz, &target.seam_gaps, released)
    }

    /// `M^e_c`: `m0c: #V×3` (M⁰_c) deformed as `gradients` deform M0, the
    /// ring where `me: #V×3` (the face they were taken from) has it and
    /// every opening's seam held at `me`'s gaps.
    pub fn restore(
        &self,
        m0c: &[[f64; 3]],
        gradients: &[[[f64; 3]; 3]],
        me: &[[f64; 3]],
    ) -> Result<Vec<[f64; 3]>, CaricReconError> {
        let delta = self.transfer.laplacian_coordinates(gradients, m0c);
        let ring: Vec<[f64; 3]> = self.ring.iter().map(|&v| me[v]).collect();
        self.meet_coordinates(&delta, &ring, &seam_gaps(&self.exaggerate, me), Released::NONE)
    }

    /// `argmin ‖L x − δ‖² + w·Σ‖(x_u − x_l) − gap‖²` for `delta: #V×3`
    /// and `gaps: #P×3` (the openings' seams held open or closed as a face
    /// has them; the `released` openings' pairs left out), the ring at
    /// `ring_xyz`.
    fn meet_coordinates(
        &self,
        delta: &[[f64; 3]],
        ring_xyz: &[[f64; 3]],
        gaps: &[[f64; 3]],
        released: Released,
    ) -> Result<Vec<[f64; 3]>, CaricReconError> {
        let b: Vec<[f64; 3]> = laplacian_coordinates(&self.l, delta)
            .into_iter()
            .map(|v| v.map(|c| -c))
            .collect();
        Ok(self.exaggerate.solve(b, ring_xyz, gaps, &released.0)?)
    }

    /// The vertices whose positions `view`'s handles fix.
    pub fn handle_vertices(&self, view: View) -> &[usize] {
        &self.view(view).handles
    }

    fn view(&self, view: View) -> &ViewSolve {
        match view {
            View::Front => &self.front,
            View::Side => &self.side,
        }
    }

    /// `M_c` from `me: #V×3` (M^e_c) and `targets` in `view`'s pixels.
    /// Handle vertices without a target keep their place in M^e_c; targets
    /// on other vertices are ignored.
    pub fn deform(
        &self,
        me: &[[f64; 3]],
        view: View,
        targets: &[VertexTarget],
    ) -> Result<Vec<[f64; 3]>, CaricReconError> {
        let vs = self.view(view);
        // Work where the view's two coordinates are separate unknowns: the
        // photo frame for the front, the face's own axes for the side.
        let to_view = |p: [f64; 3]| -> [f64; 3] {
            match view {
                View::Front => p,
                View::Side => (self.rotation.transpose() * (DVec3::from(p) - self.centre)).to_array(),
            }
        };
        let from_view = |q: [f64; 3]| -> [f64; 3] {
            match view {
                View::Front => q,
                View::Side => (self.rotation * DVec3::from(q) + self.centre).to_array(),
            }
        };
        // Which two coordinates a view's pixel (u, v) gives, and how.
        let (cu, cv) = match view {
            View::Front => (0, 1),
            View::Side => (2, 1),
        };
        let offset = match view {
            View::Front => [0.0, 0.0],
            View::Side => [self.centre.x, self.centre.y],
        };
        let local: Vec<[f64; 3]> = me.iter().map(|&p| to_view(p)).collect();
        let mut known2: Vec<[f64; 2]> = self.ring.iter().map(|&v| [local[v][cu], local[v][cv]]).collect();
        let start = known2.len();
        known2.extend(vs.handles.iter().map(|&v| [local[v][cu], local[v][cv]]));
        for h in targets {
            if let Ok(k) = vs.handles.binary_search(&h.vtx) {
                known2[start + k] = [h.target[0] - offset[0], h.target[1] - offset[1]];
            }
        }
        let local2: Vec<[f64; 2]> = local.iter().map(|p| [p[cu], p[cv]]).collect();
        // b = −LᵀL·M^e_c: keep M^e_c's Laplacian coordinates.
        let ll = laplacian_coordinates(&self.l, &laplacian_coordinates(&self.l, &local2));
        let b: Vec<[f64; 2]> = ll.into_iter().map(|v| v.map(|c| -c)).collect();
        let solved = vs.solve.solve(&b, &known2)?;
        Ok(local
            .iter()
            .zip(&solved)
            .map(|(p, s)| {
                let mut q = *p;
                q[cu] = s[0];
                q[cv] = s[1];
                from_view(q)
            })
            .collect())
    }
}

/// How strongly the exaggeration holds the openings' seams, against LᵀL's
/// entries (a vertex's diagonal is about 10–50 on the fitted faces): nearly
/// a hard constraint.
const SEAM_WEIGHT: f64 = 100.0;

/// The pairs of `rim: #P` (a closed loop's vertices) that face each other
/// across the opening on `x0: #V×3`: the loop split at its corners (the
/// vertices furthest along the face's own `across` axis, its x: an open
/// mouth taller than wide still parts upper lip from lower) into two lids,
/// each vertex of each lid with the nearest of the other, each pair once,
/// the smaller index first.
fn rim_seam(rim: &[usize], x0: &[[f64; 3]], across: DVec3) -> Vec<[usize; 2]> {
    let n = rim.len();
    let dist = |a: usize, b: usize| (0..3).map(|k| (x0[a][k] - x0[b][k]).powi(2)).sum::<f64>();
    let along = |i: &usize| DVec3::from(x0[rim[*i]]).dot(across);
    let (Some(first), Some(last)) = (
        (0..n).min_by(|a, b| along(a).total_cmp(&along(b))),
        (0..n).max_by(|a, b| along(a).total_cmp(&along(b))),
    ) else {
        return Vec::new();
    };
    let (c0, c1) = (first.min(last), first.max(last));
    let (lid0, lid1) = (&rim[c0 + 1..c1], [&rim[c1 + 1..], &rim[..c0]].concat());
    let mut pairs: Vec<[usize; 2]> = [(lid0, &lid1[..]), (&lid1[..], lid0)]
        .iter()
        .flat_map(|&(from, to)| {
            from.iter().filter_map(move |&a| {
                let b = *to.iter().min_by(|&&p, &&q| dist(a, p).total_cmp(&dist(a, q)))?;
                Some([a.min(b), a.max(b)])
            })
        })
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// `#P×3`: `x: #V×3`'s gap across each of `solve`'s pairs.
fn seam_gaps(solve: &MinQuadWithPairs, x: &[[f64; 3]]) -> Vec<[f64; 3]> {
    solve
        .pairs()
        .map(|[u, l]| std::array::from_fn(|k| x[u][k] - x[l][k]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A loop of 16 vertices round an ellipse, `a` wide along x, `b` tall.
    fn ellipse(a: f64, b: f64) -> Vec<[f64; 3]> {
        (0..16)
            .map(|k| (k as f64 * std::f64::consts::TAU / 16.0).sin_cos())
            .map(|(s, c)| [a * c, b * s, 0.0])
            .collect()
    }

    #[test]
    fn a_rim_pairs_its_upper_lid_with_its_lower_one_however_tall_it_is() {
        let rim: Vec<usize> = (0..16).collect();
        for (a, b) in [(10.0, 2.0), (10.0, 10.0), (4.0, 12.0)] {
            let x0 = ellipse(a, b);
            let pairs = rim_seam(&rim, &x0, DVec3::X);
            assert!(!pairs.is_empty());
            for [u, l] in pairs {
                // One of each pair above the corners' line, one below.
                assert!(x0[u][1] * x0[l][1] < 0.0, "{a}×{b}: {u} and {l} on one side");
            }
        }
        // A loop too small to have two lids.
        assert!(rim_seam(&[0, 1], &ellipse(10.0, 2.0), DVec3::X).is_empty());
        assert!(rim_seam(&[], &ellipse(10.0, 2.0), DVec3::X).is_empty());
    }
}
