//! A 2D deformation of a triangle mesh made injective with bounded
//! distortion: where a triangle folds, collapses or stretches past the
//! limits, the displacement there is relaxed towards its neighbours' until
//! none does.

/// What a deformation may do to each triangle. With `J` a triangle's 2×2
/// deformation gradient (rest → deformed):
/// `det J ≥ min_det` (no triangle inverted or shrunk below that fraction of
/// its area), and `‖(J − I)·e‖ ≤ max_jump` for `e` the rest frame's two axes
/// (the displacements of two points a unit apart along x or y differ by at
/// most `max_jump`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistortionLimits {
    pub min_det: f64,
    pub max_jump: f64,
}

/// What [`BoundedDistortion::apply`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistortionReport {
    /// Triangles outside the limits before.
    pub violations: usize,
    /// Relaxation rounds run.
    pub rounds: usize,
    /// The factor the whole displacement was scaled by at the end: 1 unless
    /// relaxation alone did not bring every triangle within the limits.
    pub scale: f64,
}

/// `J: 2×2` (row d: the gradient of coordinate d) of triangle `p` → `q`, or
/// `None` if the rest triangle `p` is degenerate.
pub fn deformation_gradient(p: [[f64; 2]; 3], q: [[f64; 2]; 3]) -> Option<[[f64; 2]; 2]> {
    let (a, b) = (
        [p[1][0] - p[0][0], p[1][1] - p[0][1]],
        [p[2][0] - p[0][0], p[2][1] - p[0][1]],
    );
    let det = a[0] * b[1] - b[0] * a[1];
    let tiny = f64::EPSILON * (a[0] * a[0] + a[1] * a[1] + b[0] * b[0] + b[1] * b[1]);
    // Not above the threshold, a NaN included.
    if det.abs().partial_cmp(&tiny) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let (c, d) = (
        [q[1][0] - q[0][0], q[1][1] - q[0][1]],
        [q[2][0] - q[0][0], q[2][1] - q[0][1]],
    );
    // J = [c d]·[a b]⁻¹.
    let inv = [[b[1] / det, -b[0] / det], [-a[1] / det, a[0] / det]];
    Some(std::array::from_fn(|r| {
        let row = [c[r], d[r]];
        std::array::from_fn(|k| row[0] * inv[0][k] + row[1] * inv[1][k])
    }))
}

impl DistortionLimits {
    /// Whether `j` (a deformation gradient) is within the limits, each
    /// tightened by `margin` (≥ 1).
    pub fn admits(&self, j: [[f64; 2]; 2], margin: f64) -> bool {
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        let jump = |e: usize| (j[0][e] - f64::from(u8::from(e == 0))).hypot(j[1][e] - f64::from(u8::from(e == 1)));
        det >= self.min_det * margin && jump(0).max(jump(1)) * margin <= self.max_jump
    }
}

/// How much tighter than the limits relaxation aims, so that what it leaves
/// holds at the limits themselves after rounding to f32.
const MARGIN: f64 = 1.05;
/// Relaxation rounds before the displacement is scaled down as a whole.
const MAX_ROUNDS: usize = 400;
/// Rounds per ring the active set grows by while triangles stay outside.
const ROUNDS_PER_RING: usize = 8;

/// Brings a deformation of the mesh `rest: #V×2`, `tri2vtx: #F×3` within
/// [`DistortionLimits`] on every triangle, moving only vertices not `fixed`;
/// what depends on the mesh alone (its vertex adjacency) is built once, in
/// [`BoundedDistortion::new`], for every deformation [`BoundedDistortion::apply`]
/// is given.
///
/// Each round finds the triangles outside the limits (each tightened by 5 %),
/// takes their vertices and those within a ring of them (a ring more every
/// few rounds that some remain), and sets their displacement to the mean of
/// their neighbours' (uniform weights, one Gauss–Seidel sweep), so that the
/// smallest neighbourhood that can absorb the distortion does. Relaxing the
/// whole mesh would end at the harmonic extension of the fixed vertices'
/// displacement, which for a convex fixed border at rest is the rest mesh
/// itself (Tutte): the process moves towards a map that is within limits.
/// If rounds run out, the whole displacement is scaled by the largest
/// factor in [0, 1] (bisected) that is within the limits, which exists as
/// the rest mesh is. Degenerate rest triangles are ignored.
#[derive(Debug, Clone)]
pub struct BoundedDistortion {
    rest: Vec<[f64; 2]>,
    tri2vtx: Vec<[usize; 3]>,
    /// `#V`: each vertex's neighbours along the triangles' edges.
    vtx2vtx: Vec<Vec<usize>>,
    fixed: Vec<bool>,
    limits: DistortionLimits,
}

impl BoundedDistortion {
    /// For the mesh `rest: #V×2`, `tri2vtx: #F×3` (indices below #V) with
    /// the vertices `fixed: #V` held.
    pub fn new(rest: &[[f64; 2]], tri2vtx: &[[usize; 3]], fixed: &[bool], limits: DistortionLimits) -> Self {
        assert_eq!(rest.len(), fixed.len(), "fixed has the wrong length");
        let mut vtx2vtx: Vec<Vec<usize>> = vec![Vec::new(); rest.len()];
        for t in tri2vtx {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if !vtx2vtx[a].contains(&b) {
                    vtx2vtx[a].push(b);
                    vtx2vtx[b].push(a);
                }
            }
        }
        Self {
            rest: rest.to_vec(),
            tri2vtx: tri2vtx.to_vec(),
            vtx2vtx,
            fixed: fixed.to_vec(),
            limits,
        }
    }

    /// `deformed: #V×2` brought within the limits, in place.
    pub fn apply(&self, deformed: &mut [[f64; 2]]) -> DistortionReport {
        let (rest, n) = (&self.rest, self.rest.len());
        assert_eq!(n, deformed.len(), "rest and deformed differ in length");
        let bad_tris = |x: &[[f64; 2]], margin: f64| -> Vec<usize> {
            (0..self.tri2vtx.len())
                .filter(|&t| {
                    let tri = self.tri2vtx[t];
                    deformation_gradient(tri.map(|v| rest[v]), tri.map(|v| x[v]))
                        .is_some_and(|j| !self.limits.admits(j, margin))
                })
                .collect()
        };
        let violations = bad_tris(deformed, 1.0).len();
        let mut disp: Vec<[f64; 2]> = deformed
            .iter()
            .zip(rest)
            .map(|(q, p)| [q[0] - p[0], q[1] - p[1]])
            .collect();
        let mut active = vec![false; n];
        let mut rounds = 0;
        let mut settled = false;
        while rounds < MAX_ROUNDS {
            let x: Vec<[f64; 2]> = rest
                .iter()
                .zip(&disp)
                .map(|(p, d)| [p[0] + d[0], p[1] + d[1]])
                .collect();
            let bad = bad_tris(&x, MARGIN);
            if bad.is_empty() {
                settled = true;
                break;
            }
            rounds += 1;
            active.iter_mut().for_each(|a| *a = false);
            let mut frontier: Vec<usize> = bad.iter().flat_map(|&t| self.tri2vtx[t]).collect();
            for &v in &frontier {
                active[v] = true;
            }
            for _ in 0..1 + rounds / ROUNDS_PER_RING {
                let mut next = Vec::new();
                for &v in &frontier {
                    for &w in &self.vtx2vtx[v] {
                        if !active[w] {
                            active[w] = true;
                            next.push(w);
                        }
                    }
                }
                frontier = next;
            }
            for v in (0..n).filter(|&v| active[v] && !self.fixed[v] && !self.vtx2vtx[v].is_empty()) {
                let nb = &self.vtx2vtx[v];
                let s = nb.iter().fold([0.0; 2], |s, &w| [s[0] + disp[w][0], s[1] + disp[w][1]]);
                disp[v] = [s[0] / nb.len() as f64, s[1] / nb.len() as f64];
            }
        }
        let mut scale = 1.0;
        if !settled {
            let at = |t: f64| -> Vec<[f64; 2]> {
                rest.iter()
                    .zip(&disp)
                    .map(|(p, d)| [p[0] + t * d[0], p[1] + t * d[1]])
                    .collect()
            };
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                if bad_tris(&at(mid), MARGIN).is_empty() {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            scale = lo;
        }
        for ((q, p), d) in deformed.iter_mut().zip(rest).zip(&disp) {
            *q = [p[0] + scale * d[0], p[1] + scale * d[1]];
        }
        DistortionReport {
            violations,
            rounds,
            scale,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid_tri2vtx;

    const LIMITS: DistortionLimits = DistortionLimits {
        min_det: 0.2,
        max_jump: 1.0,
    };

    fn grid(n: usize) -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Vec<bool>) {
        let rest = (0..n * n).map(|v| [(v % n) as f64, (v / n) as f64]).collect();
        let border = (0..n * n)
            .map(|v| v % n == 0 || v / n == 0 || v % n == n - 1 || v / n == n - 1)
            .collect();
        (rest, grid_tri2vtx(n, n), border)
    }

    fn worst(rest: &[[f64; 2]], x: &[[f64; 2]], t: &[[usize; 3]]) -> (f64, f64) {
        t.iter().fold((f64::INFINITY, 0.0f64), |(d, jmp), tri| {
            let j = deformation_gradient(tri.map(|v| rest[v]), tri.map(|v| x[v])).unwrap();
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            let jump = (j[0][0] - 1.0).hypot(j[1][0]).max(j[0][1].hypot(j[1][1] - 1.0));
            (d.min(det), jmp.max(jump))
        })
    }

    #[test]
    fn the_gradient_of_an_affine_map_is_its_matrix() {
        let p = [[0.0, 0.0], [2.0, 0.5], [0.3, 1.7]];
        let m = [[1.2, -0.4], [0.7, 0.9]];
        let q = p.map(|v| {
            [
                m[0][0] * v[0] + m[0][1] * v[1] + 5.0,
                m[1][0] * v[0] + m[1][1] * v[1] - 2.0,
            ]
        });
        let j = deformation_gradient(p, q).unwrap();
        for r in 0..2 {
            for c in 0..2 {
                assert!((j[r][c] - m[r][c]).abs() < 1e-12);
            }
        }
        assert!(deformation_gradient([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], q).is_none());
    }

    #[test]
    fn a_fold_is_undone_and_the_rest_left_alone() {
        let (rest, t, fixed) = grid(21);
        // The middle column pushed 3 cells right: the cells it crosses fold.
        let mut x = rest.clone();
        for (v, p) in x.iter_mut().enumerate() {
            let (i, j) = (v % 21, v / 21);
            if i == 10 && (5..=15).contains(&j) {
                p[0] += 3.0;
            }
        }
        let before = worst(&rest, &x, &t);
        assert!(before.0 < 0.0, "{before:?}");
        let report = BoundedDistortion::new(&rest, &t, &fixed, LIMITS).apply(&mut x);
        assert!(report.violations > 0 && report.scale == 1.0, "{report:?}");
        let (det, jump) = worst(&rest, &x, &t);
        assert!(det >= 0.2 && jump <= 1.0, "det {det}, jump {jump}");
        // The push survives in part, and far from it nothing moved.
        assert!(x[10 * 21 + 10][0] - 10.0 > 0.5, "{:?}", x[10 * 21 + 10]);
        assert_eq!(x[2 * 21 + 2], rest[2 * 21 + 2]);
        for (v, f) in fixed.iter().enumerate() {
            if *f {
                assert_eq!(x[v], rest[v]);
            }
        }
    }

    #[test]
    fn a_deformation_within_the_limits_is_kept_exactly() {
        let (rest, t, fixed) = grid(15);
        let mut x: Vec<[f64; 2]> = rest
            .iter()
            .map(|p| {
                [
                    p[0] + 0.3 * (p[1] * 0.4).sin() * (p[0] * std::f64::consts::PI / 14.0).sin(),
                    p[1],
                ]
            })
            .collect();
        let want = x.clone();
        let report = BoundedDistortion::new(&rest, &t, &fixed, LIMITS).apply(&mut x);
        assert_eq!(
            report,
            DistortionReport {
                violations: 0,
                rounds: 0,
                scale: 1.0
            }
        );
        assert_eq!(x, want);
    }

    #[test]
    fn a_stretch_past_the_jump_limit_is_spread_out() {
        let (rest, t, fixed) = grid(31);
        // One vertex pulled 6 cells up: its triangles stretch 7×.
        let mut x = rest.clone();
        x[15 * 31 + 15][1] -= 6.0;
        BoundedDistortion::new(&rest, &t, &fixed, LIMITS).apply(&mut x);
        let (det, jump) = worst(&rest, &x, &t);
        assert!(det >= 0.2 && jump <= 1.0, "det {det}, jump {jump}");
    }
}
