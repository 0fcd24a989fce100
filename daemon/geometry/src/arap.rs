//! As-rigid-as-possible deformation of a 2D triangle mesh, driven by soft
//! constraints on points inside its triangles.

use faer::sparse::{SparseColMat, Triplet};

use crate::cotmatrix;
use crate::min_quad_with_fixed::{MinQuadWithFixed, SolveError};

/// A point of the rest mesh that should move to a target: the point
/// `Σ_k bary[k]·x[tri2vtx[tri][k]]`, pulled with `weight·‖point − target‖²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArapConstraint {
    pub tri: usize,
    /// Barycentric coordinates in `tri` (summing to 1; any point of the plane
    /// is allowed, though one inside the triangle is the usual case).
    pub bary: [f64; 3],
    /// ≥ 0, in the units of the rigidity term (area): a weight of about a
    /// triangle's area pulls about as hard as that triangle resists.
    pub weight: f64,
}

/// Why an ARAP deformation could not be set up or solved.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ArapError {
    #[error("triangle {tri} refers to vertex {vtx}, out of range for {n} vertices")]
    VertexOutOfRange { tri: usize, vtx: usize, n: usize },
    #[error("a rest position is not finite")]
    NonFiniteRest,
    #[error("constraint {k} lies in triangle {tri}, out of range for {n} triangles")]
    ConstraintOutOfRange { k: usize, tri: usize, n: usize },
    #[error("constraint {k} has a negative or non-finite weight or coordinates")]
    BadConstraint { k: usize },
    #[error("targets has {got} rows, but there are {expected} constraints")]
    TargetsLength { got: usize, expected: usize },
    #[error("target {k} is not finite")]
    NonFiniteTarget { k: usize },
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// Minimises, over the deformed positions `x: #V×2`,
///
/// `E(x) = Σ_t area_t·min_{R_t ∈ SO(2)} ‖J_t(x) − R_t‖²_F + Σ_c w_c‖Σ_k b_ck x_k − target_c‖²`
///
/// with `J_t` the (constant) deformation gradient of triangle `t` from the
/// rest mesh to `x`, and the `fixed` vertices held at their rest positions
/// (Sorkine and Alexa's ARAP, in the plane, with soft barycentric handles, as
/// image-retargeting warps use it).
///
/// Local/global iterations: with the rotations fixed, `E` is quadratic in
/// `x` with the matrix `−L + Σ_c w_c b_c b_cᵀ` (`L` the cotangent Laplacian of
/// the rest mesh, [`cotmatrix`]), which depends on the rest mesh and on the
/// constraints' triangles, coordinates and weights but not on the targets:
/// [`Arap::precompute`] factorizes it once and [`Arap::solve`] reuses it for
/// any targets. The first global step uses `R = I` (the linear,
/// Laplacian-editing solution); each further iteration fits the rotations
/// to the current `x` (closed form in 2D) and solves again, so `E` never
/// increases.
///
/// Every connected component needs a fixed vertex or a constraint for the
/// system to be definite; a rest triangle of zero area contributes nothing.
#[derive(Debug)]
pub struct Arap {
    /// `tri2vtx: #F×3` of the rest mesh.
    tri2vtx: Vec<[usize; 3]>,
    /// Gradients of the three hat functions `∇φ_k`, `#F×3×2`, so that
    /// `J_t = Σ_k x_k ⊗ ∇φ_k`.
    tri2grad: Vec<[[f64; 2]; 3]>,
    /// `#F`.
    tri2area: Vec<f64>,
    constraints: Vec<ArapConstraint>,
    /// `vtx2xy: #V×2` of the rest mesh.
    rest: Vec<[f64; 2]>,
    /// Rest positions of the fixed vertices, in the order given.
    fixed_xy: Vec<[f64; 2]>,
    solver: MinQuadWithFixed,
}

impl Arap {
    /// Factorizes the global step for the rest mesh `vtx2xy: #V×2`,
    /// `tri2vtx: #F×3`, the `constraints: #C` and the `fixed` vertices
    /// (distinct indices, held at their rest positions).
    pub fn precompute(
        vtx2xy: &[[f64; 2]],
        tri2vtx: &[[usize; 3]],
        constraints: &[ArapConstraint],
        fixed: &[usize],
    ) -> Result<Self, ArapError> {
        let n = vtx2xy.len();
        if vtx2xy.iter().flatten().any(|c| !c.is_finite()) {
            return Err(ArapError::NonFiniteRest);
        }
        for (tri, t) in tri2vtx.iter().enumerate() {
            if let Some(&vtx) = t.iter().find(|&&v| v >= n) {
                return Err(ArapError::VertexOutOfRange { tri, vtx, n });
            }
        }
        for (k, c) in constraints.iter().enumerate() {
            if c.tri >= tri2vtx.len() {
                return Err(ArapError::ConstraintOutOfRange {
                    k,
                    tri: c.tri,
                    n: tri2vtx.len(),
                });
            }
            if !(c.weight >= 0.0 && c.weight.is_finite() && c.bary.iter().all(|b| b.is_finite())) {
                return Err(ArapError::BadConstraint { k });
            }
        }

        let (tri2grad, tri2area): (Vec<_>, Vec<_>) =
            tri2vtx.iter().map(|t| hat_gradients(t.map(|v| vtx2xy[v]))).unzip();

        let vtx2xyz: Vec<[f64; 3]> = vtx2xy.iter().map(|p| [p[0], p[1], 0.0]).collect();
        let mut entries: Vec<Triplet<usize, usize, f64>> = cotmatrix(&vtx2xyz, tri2vtx)
            .triplet_iter()
            .map(|t| Triplet::new(t.row, t.col, -t.val))
            .collect();
        for c in constraints {
            let t = tri2vtx[c.tri];
            for (k, &i) in t.iter().enumerate() {
                for (l, &j) in t.iter().enumerate() {
                    entries.push(Triplet::new(i, j, c.weight * c.bary[k] * c.bary[l]));
                }
            }
        }
        let a = SparseColMat::try_new_from_triplets(n, n, &entries)
            .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        let solver = MinQuadWithFixed::precompute(&a, fixed)?;
        Ok(Self {
            tri2vtx: tri2vtx.to_vec(),
            tri2grad,
            tri2area,
            constraints: constraints.to_vec(),
            rest: vtx2xy.to_vec(),
            fixed_xy: fixed.iter().map(|&v| vtx2xy[v]).collect(),
            solver,
        })
    }

    /// The deformed positions `x: #V×2` for `targets: #C×2` (in the order of
    /// the constraints) after the `R = I` solve and `iterations` further
    /// local/global iterations.
    pub fn solve(&self, targets: &[[f64; 2]], iterations: usize) -> Result<Vec<[f64; 2]>, ArapError> {
        self.check_targets(targets)?;
        let mut rotations = vec![[[1.0, 0.0], [0.0, 1.0]]; self.tri2vtx.len()];
        let mut x = self.global_step(&rotations, targets)?;
        for _ in 0..iterations {
            for (r, t) in rotations.iter_mut().zip(0..) {
                *r = closest_rotation(self.jacobian(t, &x));
            }
            x = self.global_step(&rotations, targets)?;
        }
        Ok(x)
    }

    /// `E(x)` for `vtx2xy: #V×2` and `targets: #C×2`, each rotation the best
    /// one for `x`.
    pub fn energy(&self, vtx2xy: &[[f64; 2]], targets: &[[f64; 2]]) -> Result<f64, ArapError> {
        self.check_targets(targets)?;
        assert_eq!(vtx2xy.len(), self.rest.len(), "x has the wrong number of rows");
        let rigidity: f64 = (0..self.tri2vtx.len())
            .map(|t| {
                let j = self.jacobian(t, vtx2xy);
                let r = closest_rotation(j);
                self.tri2area[t]
                    * (0..2)
                        .flat_map(|d| (0..2).map(move |e| (j[d][e] - r[d][e]).powi(2)))
                        .sum::<f64>()
            })
            .sum();
        let handles: f64 = self
            .constraints
            .iter()
            .zip(targets)
            .map(|(c, q)| {
                let p = self.point(c, vtx2xy);
                c.weight * ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
            })
            .sum();
        Ok(rigidity + handles)
    }

    /// Where constraint `c`'s point lies under `vtx2xy: #V×2`.
    pub fn point(&self, c: &ArapConstraint, vtx2xy: &[[f64; 2]]) -> [f64; 2] {
        let t = self.tri2vtx[c.tri];
        std::array::from_fn(|d| (0..3).map(|k| c.bary[k] * vtx2xy[t[k]][d]).sum())
    }

    /// The rest positions, `#V×2`.
    pub fn rest(&self) -> &[[f64; 2]] {
        &self.rest
    }

    fn check_targets(&self, targets: &[[f64; 2]]) -> Result<(), ArapError> {
        if targets.len() != self.constraints.len() {
            return Err(ArapError::TargetsLength {
                got: targets.len(),
                expected: self.constraints.len(),
            });
        }
        match targets.iter().position(|q| !q[0].is_finite() || !q[1].is_finite()) {
            Some(k) => Err(ArapError::NonFiniteTarget { k }),
            None => Ok(()),
        }
    }

    /// `J_t: 2×2` (row d: the gradient of coordinate d) under `x: #V×2`.
    fn jacobian(&self, t: usize, x: &[[f64; 2]]) -> [[f64; 2]; 2] {
        let (tri, g) = (self.tri2vtx[t], self.tri2grad[t]);
        std::array::from_fn(|d| std::array::from_fn(|e| (0..3).map(|k| x[tri[k]][d] * g[k][e]).sum()))
    }

    /// The minimiser of `E` for fixed `rotations: #F×2×2`.
    fn global_step(&self, rotations: &[[[f64; 2]; 2]], targets: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, ArapError> {
        // E = xᵀ(−L + Σ w b bᵀ)x − 2xᵀr + const, minimised where A x = r:
        // MinQuadWithFixed's ½xᵀAx + xᵀb with b = −r.
        let mut b = vec![[0.0; 2]; self.rest.len()];
        for (((tri, g), &area), r) in self
            .tri2vtx
            .iter()
            .zip(&self.tri2grad)
            .zip(&self.tri2area)
            .zip(rotations)
        {
            for k in 0..3 {
                for d in 0..2 {
                    b[tri[k]][d] -= area * (r[d][0] * g[k][0] + r[d][1] * g[k][1]);
                }
            }
        }
        for (c, q) in self.constraints.iter().zip(targets) {
            for (k, &v) in self.tri2vtx[c.tri].iter().enumerate() {
                for d in 0..2 {
                    b[v][d] -= c.weight * c.bary[k] * q[d];
                }
            }
        }
        Ok(self.solver.solve(&b, &self.fixed_xy)?)
    }
}

/// `(∇φ_k: #3×2, area)` of a triangle with corners `p`: the gradients of
/// its three hat functions, or zeros (and zero area) if it is degenerate.
fn hat_gradients(p: [[f64; 2]; 3]) -> ([[f64; 2]; 3], f64) {
    let dblarea = (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
    let sq: f64 = (0..3)
        .map(|k| (p[(k + 1) % 3][0] - p[k][0]).powi(2) + (p[(k + 1) % 3][1] - p[k][1]).powi(2))
        .sum();
    // cotmatrix's threshold, so that both see the same triangles as
    // degenerate (and NaN fails it).
    let sound = dblarea.abs() > f64::EPSILON * sq;
    if !sound {
        return ([[0.0; 2]; 3], 0.0);
    }
    // ∇φ_k is the edge opposite corner k turned by 90°, over twice the area.
    let grad = [0, 1, 2].map(|k| {
        let (a, b) = (p[(k + 1) % 3], p[(k + 2) % 3]);
        [(a[1] - b[1]) / dblarea, (b[0] - a[0]) / dblarea]
    });
    (grad, 0.5 * dblarea.abs())
}

/// The rotation `R ∈ SO(2)` nearest `j: 2×2` in the Frobenius norm (the
/// polar factor, reflections excluded; the identity when `j` has no
/// rotational part at all).
fn closest_rotation(j: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let theta = (j[1][0] - j[0][1]).atan2(j[0][0] + j[1][1]);
    let (s, c) = theta.sin_cos();
    [[c, -s], [s, c]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid_tri2vtx;

    /// An `nx × ny` grid of spacing `h` and, in every `stride`-th triangle,
    /// one constraint of weight `weight` at a point that varies inside it.
    fn setup(
        nx: usize,
        ny: usize,
        h: f64,
        stride: usize,
        weight: f64,
    ) -> (Vec<[f64; 2]>, Vec<[usize; 3]>, Vec<ArapConstraint>) {
        let vtx2xy = (0..nx * ny)
            .map(|v| [(v % nx) as f64 * h, (v / nx) as f64 * h])
            .collect();
        let tri2vtx = grid_tri2vtx(nx, ny);
        let constraints = (0..tri2vtx.len())
            .step_by(stride)
            .map(|tri| {
                let (a, b) = (
                    0.1 + 0.8 * (tri as f64 * 0.618).fract(),
                    0.1 + 0.8 * (tri as f64 * 0.377).fract(),
                );
                let (a, b) = (a * (1.0 - 0.5 * b), 0.5 * b);
                ArapConstraint {
                    tri,
                    bary: [1.0 - a - b, a, b],
                    weight,
                }
            })
            .collect();
        (vtx2xy, tri2vtx, constraints)
    }

    fn boundary(nx: usize, ny: usize) -> Vec<usize> {
        (0..nx * ny)
            .filter(|&v| v % nx == 0 || v / nx == 0 || v % nx == nx - 1 || v / nx == ny - 1)
            .collect()
    }

    fn max_dist(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(0.0, f64::max)
    }

    fn rest_targets(arap: &Arap, cs: &[ArapConstraint]) -> Vec<[f64; 2]> {
        cs.iter().map(|c| arap.point(c, arap.rest())).collect()
    }

    #[test]
    fn zero_displacement_is_the_identity() {
        let (x0, t, cs) = setup(12, 9, 10.0, 3, 100.0);
        for fixed in [boundary(12, 9), vec![]] {
            let arap = Arap::precompute(&x0, &t, &cs, &fixed).unwrap();
            let x = arap.solve(&rest_targets(&arap, &cs), 5).unwrap();
            assert!(max_dist(&x, &x0) < 1e-6, "{}", max_dist(&x, &x0));
        }
    }

    #[test]
    fn translating_every_constraint_with_a_free_border_translates_the_mesh() {
        let (x0, t, cs) = setup(10, 8, 10.0, 5, 50.0);
        let arap = Arap::precompute(&x0, &t, &cs, &[]).unwrap();
        let shift = [13.0, -7.5];
        let q: Vec<_> = rest_targets(&arap, &cs)
            .iter()
            .map(|p| [p[0] + shift[0], p[1] + shift[1]])
            .collect();
        let want: Vec<_> = x0.iter().map(|p| [p[0] + shift[0], p[1] + shift[1]]).collect();
        for iterations in [0, 3] {
            let x = arap.solve(&q, iterations).unwrap();
            assert!(max_dist(&x, &want) < 1e-6, "{}", max_dist(&x, &want));
        }
    }

    #[test]
    fn a_rigid_rotation_is_reproduced() {
        // Only two constraints, at opposite corners: the linear (R = I)
        // solve shrinks the mesh, the iterations must find the rotation.
        let (nx, ny, h) = (9, 7, 10.0);
        let (x0, t, _) = setup(nx, ny, h, 1, 0.0);
        let cs = [
            ArapConstraint {
                tri: 0,
                bary: [1.0, 0.0, 0.0],
                weight: 1e4,
            },
            ArapConstraint {
                tri: t.len() - 2,
                bary: [0.0, 0.0, 1.0],
                weight: 1e4,
            },
        ];
        let arap = Arap::precompute(&x0, &t, &cs, &[]).unwrap();
        let (s, c) = 0.5f64.sin_cos(); // about 29°
        let centre = [40.0, 30.0];
        let rot = |p: &[f64; 2]| {
            let (u, v) = (p[0] - centre[0], p[1] - centre[1]);
            [centre[0] + c * u - s * v, centre[1] + s * u + c * v]
        };
        let q: Vec<_> = rest_targets(&arap, &cs).iter().map(rot).collect();
        let want: Vec<_> = x0.iter().map(rot).collect();
        let linear = max_dist(&arap.solve(&q, 0).unwrap(), &want);
        let x = arap.solve(&q, 200).unwrap();
        assert!(linear > 1.0, "the linear solve is already rigid: {linear}");
        assert!(
            max_dist(&x, &want) < 1e-3 * h,
            "{} (linear {linear})",
            max_dist(&x, &want)
        );
    }

    #[test]
    fn the_energy_decreases_over_iterations_and_heavy_handles_land_on_their_targets() {
        let (nx, ny) = (20, 16);
        let (x0, t, mut cs) = setup(nx, ny, 10.0, 7, 0.0);
        // Push a disc of handles outward by up to 20 px (about 2 cells), a
        // deformation no rigid map gives.
        let centre = [95.0, 75.0];
        let mut q = Vec::new();
        let mut pushed = Vec::new();
        let arap0 = Arap::precompute(&x0, &t, &cs, &boundary(nx, ny)).unwrap();
        cs.retain(|c| {
            let p = arap0.point(c, &x0);
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            let r = dx.hypot(dy);
            if r < 50.0 && r > 5.0 {
                let f = 1.0 + 20.0 / r * (1.0 - r / 50.0);
                q.push([centre[0] + f * dx, centre[1] + f * dy]);
                pushed.push(p);
                true
            } else {
                false
            }
        });
        assert!(cs.len() > 20);
        for weight in [10.0, 1e5] {
            cs.iter_mut().for_each(|c| c.weight = weight);
            let arap = Arap::precompute(&x0, &t, &cs, &boundary(nx, ny)).unwrap();
            let energies: Vec<f64> = (0..8)
                .map(|it| arap.energy(&arap.solve(&q, it).unwrap(), &q).unwrap())
                .collect();
            for e in energies.windows(2) {
                assert!(e[1] <= e[0] * (1.0 + 1e-9), "{energies:?}");
            }
            // The fitted rotations do better than R = I, and the iterations settle.
            assert!(energies[1] < 0.995 * energies[0], "{energies:?}");
            assert!(
                energies[6] - energies[7] < 1e-3 * (energies[0] - energies[1]),
                "{energies:?}"
            );
            let x = arap.solve(&q, 8).unwrap();
            let miss = cs.iter().zip(&q).map(|(c, q)| {
                let p = arap.point(c, &x);
                (p[0] - q[0]).hypot(p[1] - q[1])
            });
            let miss = miss.fold(0.0, f64::max);
            if weight > 1e4 {
                // The handles are sparse (one in seven triangles) and
                // consistent, so the mesh can meet them all.
                assert!(miss < 0.05, "heavy handles miss by {miss} px");
            } else {
                assert!(miss > 0.05, "light handles should compromise");
            }
            for &v in &boundary(nx, ny) {
                assert_eq!(x[v], x0[v]);
            }
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let (x0, t, cs) = setup(4, 4, 1.0, 2, 1.0);
        let c = |tri, weight| ArapConstraint {
            tri,
            bary: [0.2, 0.3, 0.5],
            weight,
        };
        assert_eq!(
            Arap::precompute(&x0, &[[0, 1, 16]], &[], &[0]).unwrap_err(),
            ArapError::VertexOutOfRange { tri: 0, vtx: 16, n: 16 }
        );
        assert_eq!(
            Arap::precompute(&x0, &t, &[c(18, 1.0)], &[]).unwrap_err(),
            ArapError::ConstraintOutOfRange { k: 0, tri: 18, n: 18 }
        );
        assert_eq!(
            Arap::precompute(&x0, &t, &[c(1, -1.0)], &[]).unwrap_err(),
            ArapError::BadConstraint { k: 0 }
        );
        assert_eq!(
            Arap::precompute(&x0, &t, &[c(1, f64::NAN)], &[]).unwrap_err(),
            ArapError::BadConstraint { k: 0 }
        );
        let mut nan = x0.clone();
        nan[3][1] = f64::INFINITY;
        assert_eq!(
            Arap::precompute(&nan, &t, &cs, &[]).unwrap_err(),
            ArapError::NonFiniteRest
        );
        // Nothing holds the mesh in place.
        assert_eq!(
            Arap::precompute(&x0, &t, &[], &[]).unwrap_err(),
            ArapError::Solve(SolveError::NotPositiveDefinite)
        );
        let arap = Arap::precompute(&x0, &t, &cs, &[]).unwrap();
        assert_eq!(
            arap.solve(&[[0.0; 2]], 1).unwrap_err(),
            ArapError::TargetsLength {
                got: 1,
                expected: cs.len()
            }
        );
        let mut q = rest_targets(&arap, &cs);
        q[2][0] = f64::NAN;
        assert_eq!(arap.solve(&q, 1).unwrap_err(), ArapError::NonFiniteTarget { k: 2 });
    }
}
