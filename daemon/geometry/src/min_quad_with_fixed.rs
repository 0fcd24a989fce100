//! Minimising a sparse quadratic energy subject to fixed values.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_lower_triangular_transpose_in_place,
};
use faer::sparse::{SparseColMat, SymbolicSparseColMat, Triplet};
use faer::{Conj, Mat, MatMut, Par, Side};

use crate::cotmatrix::sparse_times_dense;

/// Why a constrained quadratic could not be set up or solved.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SolveError {
    #[error("A must be square, but it is {nrows}×{ncols}")]
    NotSquare { nrows: usize, ncols: usize },
    #[error("known[{k}] = {vtx} is out of range for a system in {n} variables")]
    KnownOutOfRange { k: usize, vtx: usize, n: usize },
    #[error("vertex {vtx} appears more than once in known")]
    KnownRepeated { vtx: usize },
    #[error(
        "the unknown-unknown block of A is not (numerically) positive definite \
         (does every connected component have a known vertex? is A = −L rather than L?)"
    )]
    NotPositiveDefinite,
    #[error("sparse factorization failed: {0}")]
    Factorization(String),
    #[error("b has {got} rows, but A is {expected}×{expected}")]
    BLength { got: usize, expected: usize },
    #[error("y has {got} rows, but {expected} vertices are known")]
    YLength { got: usize, expected: usize },
    #[error("a penalized pair's vertex {vtx} is known or out of range")]
    PairNotUnknown { vtx: usize },
    #[error("{got} gaps for {expected} penalized pairs")]
    PairsLength { got: usize, expected: usize },
    #[error("{got} release flags for {expected} groups of penalized pairs")]
    GroupsLength { got: usize, expected: usize },
}

/// Minimises `½ xᵀAx + xᵀb` over `x: #V×D` subject to `x[known[k]] = y[k]`,
/// libigl's `min_quad_with_fixed` without linear equality constraints.
///
/// Splitting `x` into unknowns `u` and knowns `k`, the minimiser is
/// `x_u = −A_uu⁻¹ (b_u + A_uk y)`. [`MinQuadWithFixed::precompute`] builds
/// `A_uu`, `A_uk` and the sparse Cholesky factorization of `A_uu`, which must
/// be positive definite; [`MinQuadWithFixed::solve`] is then two triangular
/// solves per column, for any `b` and `y`.
///
/// Typical uses with the cotangent Laplacian `L` ([`crate::cotmatrix`]):
/// * Laplacian editing, `min ‖L x − δ'‖²` for target Laplacian coordinates
///   `δ'` with anchors known: `A = LᵀL` (or `LᵀM⁻¹L` with the mass matrix
///   `M`, [`crate::massmatrix_barycentric`]), `b = −Lᵀδ'`. With
///   `δ' = L x0` and `y` taken from `x0`, the solve returns `x0`.
/// * Harmonic (Dirichlet) interpolation, `min ½ xᵀ(−L)x`: `A = −L`, `b = 0`.
///
/// Soft terms (e.g. `w‖x_i − p_i‖²`) go into `A` and `b` before
/// precomputing. Only the symmetric part `½(A + Aᵀ)` enters the energy, so
/// that is what is used: pass the full matrix, not one triangle of it.
///
/// Factorization and solves run with `Par::Seq` whatever faer's global
/// setting: on the 2-core target machines threading was measured about 20×
/// slower for 30k unknowns. The factorization is faer's supernodal one; the
/// solves go through the factor's columns ([`Cholesky`]).
#[derive(Debug)]
pub struct MinQuadWithFixed {
    /// `#V`.
    num_vtx: usize,
    /// Vertex of each unknown, `#U`, in the factor's (fill-reducing) order.
    unknown: Vec<usize>,
    /// `known: #K` as given to `precompute`.
    known: Vec<usize>,
    /// `A_uk: #U×#K`, rows in the order of `unknown`, columns in the order
    /// of `known`.
    a_uk: SparseColMat<usize, f64>,
    factor: Factor,
}

/// How the solves read `A_uu`'s Cholesky factor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Cholesky {
    /// Column by column (the factor copied out of its supernodes, its
    /// padding dropped): for mesh-sized systems (7k unknowns, 1–3
    /// right-hand sides) the solves run 1.3–2.5× faster than faer's
    /// supernodal ones, whose many small dense blocks cost more than they
    /// save; the copy adds a fifth to three quarters to the factorization,
    /// once (BENCHMARKS.md). faer's own column-wise (simplicial)
    /// factorization gives the same solves but factorizes 2.6× slower.
    #[default]
    Columns,
    /// faer's supernodal solve.
    Supernodal,
}

#[derive(Debug)]
enum Factor {
    /// `L: #U×#U`, lower triangular, each column's diagonal entry first.
    Columns(SparseColMat<u32, f64>),
    Supernodal {
        symbolic: SymbolicCholesky<usize>,
        values: Vec<f64>,
    },
}

impl MinQuadWithFixed {
    /// Splits `A: #V×#V` by `known: #K` (distinct vertex indices) and
    /// factorizes `A_uu`.
    pub fn precompute(a: &SparseColMat<usize, f64>, known: &[usize]) -> Result<Self, SolveError> {
        Self::precompute_with(a, known, Cholesky::default())
    }

    /// [`MinQuadWithFixed::precompute`], the solves reading the factor as
    /// `layout` says.
    pub fn precompute_with(
        a: &SparseColMat<usize, f64>,
        known: &[usize],
        layout: Cholesky,
    ) -> Result<Self, SolveError> {
        let (n, ncols) = (a.nrows(), a.ncols());
        if n != ncols {
            return Err(SolveError::NotSquare { nrows: n, ncols });
        }
        let slot = split(n, known)?;
        let unknown: Vec<usize> = (0..n).filter(|&v| matches!(slot[v], Slot::Unknown(_))).collect();
        let num_u = unknown.len();

        // Symmetrise on the fly: each stored a_ij adds a_ij/2 to (i, j) and to
        // (j, i). A_uu keeps its lower triangle only, which is all the
        // factorization reads.
        let mut uu = Vec::with_capacity(a.compute_nnz());
        let mut uk = Vec::new();
        for j in 0..n {
            for (&i, &v) in a.row_idx_of_col_raw(j).iter().zip(a.val_of_col(j)) {
                match (slot[i], slot[j]) {
                    (Slot::Unknown(p), Slot::Unknown(q)) => {
                        let w = if p == q { v } else { 0.5 * v };
                        uu.push(Triplet::new(p.max(q), p.min(q), w));
                    }
                    (Slot::Unknown(p), Slot::Known(k)) | (Slot::Known(k), Slot::Unknown(p)) => {
                        uk.push(Triplet::new(p, k, 0.5 * v));
                    }
                    (Slot::Known(_), Slot::Known(_)) => {}
                }
            }
        }
        let a_uu = SparseColMat::try_new_from_triplets(num_u, num_u, &uu)
            .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;

        let symbolic = factorize_symbolic_cholesky(
            a_uu.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        let mut values = vec![0.0; symbolic.len_val()];
        let par = Par::Seq;
        let mut mem = MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
            .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                a_uu.as_ref(),
                Side::Lower,
                LltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|_| SolveError::NotPositiveDefinite)?;

        // Everything from here on in the factor's order: its row q is the
        // unknown `order[q]` (faer factors P·A_uu·Pᵀ, (P·x)_q = x[order[q]]).
        let order: Vec<usize> = match symbolic.perm() {
            Some(perm) => perm.arrays().0.to_vec(),
            None => (0..num_u).collect(),
        };
        let mut rank = vec![0; num_u];
        for (q, &p) in order.iter().enumerate() {
            rank[p] = q;
        }
        let uk: Vec<_> = uk.iter().map(|t| Triplet::new(rank[t.row], t.col, t.val)).collect();
        let a_uk = SparseColMat::try_new_from_triplets(num_u, known.len(), &uk)
            .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        // (faer makes a tiny system's factor simplicial even when asked
        // for supernodes: that one is columns already.)
        let factor = match (layout, symbolic.raw()) {
            (Cholesky::Supernodal, SymbolicCholeskyRaw::Supernodal(_)) => Factor::Supernodal { symbolic, values },
            _ => Factor::Columns(columns(&symbolic, &values)),
        };
        if !recovers_a_probe(&a_uu, &order, &factor) {
            return Err(SolveError::NotPositiveDefinite);
        }
        Ok(Self {
            num_vtx: n,
            unknown: order.iter().map(|&p| unknown[p]).collect(),
            known: known.to_vec(),
            a_uk,
            factor,
        })
    }

    /// How many vertices are known (`y`'s rows).
    pub fn num_known(&self) -> usize {
        self.known.len()
    }

    /// The minimiser `x: #V×D` for `b: #V×D` and known values `y: #K×D`
    /// (`y[k]` for vertex `known[k]`); all `D` columns share the factorization.
    pub fn solve<const D: usize>(&self, b: &[[f64; D]], y: &[[f64; D]]) -> Result<Vec<[f64; D]>, SolveError> {
        if b.len() != self.num_vtx {
            return Err(SolveError::BLength {
                got: b.len(),
                expected: self.num_vtx,
            });
        }
        if y.len() != self.known.len() {
            return Err(SolveError::YLength {
                got: y.len(),
                expected: self.known.len(),
            });
        }
        let a_uk_y = sparse_times_dense(self.a_uk.as_ref(), y);
        let mut rhs = Mat::<f64>::from_fn(self.unknown.len(), D, |p, d| -(b[self.unknown[p]][d] + a_uk_y[p][d]));
        self.factor.solve_in_place(rhs.as_mut());

        let mut x = vec![[0.0; D]; self.num_vtx];
        for (p, &v) in self.unknown.iter().enumerate() {
            x[v] = std::array::from_fn(|d| rhs[(p, d)]);
        }
        for (&v, &yk) in self.known.iter().zip(y) {
            x[v] = yk;
        }
        Ok(x)
    }
}

impl Factor {
    /// `rhs ← A_uu⁻¹·rhs`, `rhs: #U×D` in the factor's order.
    fn solve_in_place(&self, mut rhs: MatMut<'_, f64>) {
        let par = Par::Seq;
        match self {
            Factor::Columns(l) => {
                solve_lower_triangular_in_place(l.as_ref(), Conj::No, rhs.as_mut(), par);
                solve_lower_triangular_transpose_in_place(l.as_ref(), Conj::No, rhs, par);
            }
            Factor::Supernodal { symbolic, values } => {
                let SymbolicCholeskyRaw::Supernodal(supernodal) = symbolic.raw() else {
                    unreachable!("factorized supernodally");
                };
                let mut mem = MemBuffer::new(supernodal.solve_in_place_scratch::<f64>(rhs.ncols(), par));
                SupernodalLltRef::new(supernodal, values).solve_in_place_with_conj(
                    Conj::No,
                    rhs,
                    par,
                    MemStack::new(&mut mem),
                );
            }
        }
    }
}

/// The factor `values` (laid out by `symbolic`) as one sparse
/// lower-triangular matrix, each column's rows ascending (its diagonal
/// first), the supernodes' padding (exact zeros) left out.
fn columns(symbolic: &SymbolicCholesky<usize>, values: &[f64]) -> SparseColMat<u32, f64> {
    let n = symbolic.nrows();
    let (col_ptr, row_idx, val) = match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(simplicial) => (
            simplicial.col_ptr().to_vec(),
            simplicial.row_idx().to_vec(),
            values.to_vec(),
        ),
        SymbolicCholeskyRaw::Supernodal(supernodal) => {
            let factor = SupernodalLltRef::new(supernodal, values);
            let mut col_ptr = Vec::with_capacity(n + 1);
            let (mut row_idx, mut val) = (Vec::with_capacity(values.len()), Vec::with_capacity(values.len()));
            col_ptr.push(0);
            for s in 0..supernodal.n_supernodes() {
                let node = factor.supernode(s);
                let (start, block) = (node.start(), node.val());
                let size = block.ncols();
                for c in 0..size {
                    // The block's rows: its own columns, then its pattern
                    // (ascending, below them).
                    let rows = (start..start + size).chain(node.pattern().iter().copied());
                    for (r, i) in rows.enumerate().skip(c) {
                        let v = block[(r, c)];
                        if v != 0.0 || r == c {
                            row_idx.push(i);
                            val.push(v);
                        }
                    }
                    col_ptr.push(row_idx.len());
                }
            }
            (col_ptr, row_idx, val)
        }
    };
    // u32 indices: a tenth faster than usize ones (less to read per entry).
    let narrow = |v: Vec<usize>| v.into_iter().map(|i| i as u32).collect();
    SparseColMat::new(
        SymbolicSparseColMat::new_checked(n, n, narrow(col_ptr), None, narrow(row_idx)),
        val,
    )
}

/// Whether `factor` solves `A_uu z = A_uu r` back to `r` for a fixed probe
/// `r` (`a_uu`: lower triangle; the factor's row q is `a_uu`'s `order[q]`).
///
/// faer rejects only pivots that round to ≤ 0, but a singular `A_uu` (an
/// unanchored connected component, an empty row) usually leaves a tiny
/// positive one instead, and the solve would return garbage. A sound
/// factorization recovers `r` to about cond(A_uu)·ε; a singular one is off by
/// O(1) along the null space. The threshold rejects cond ≳ 10¹², where the
/// solution would have few correct digits anyway. Costs one solve.
fn recovers_a_probe(a_uu: &SparseColMat<usize, f64>, order: &[usize], factor: &Factor) -> bool {
    let n = a_uu.nrows();
    let probe: Vec<f64> = (0..n).map(|p| 1.0 + (p as f64 * 0.618_033_988_7).fract()).collect();
    let mut a_probe = vec![0.0; n];
    for j in 0..n {
        for (&i, &v) in a_uu.row_idx_of_col_raw(j).iter().zip(a_uu.val_of_col(j)) {
            a_probe[i] += v * probe[j];
            if i != j {
                a_probe[j] += v * probe[i];
            }
        }
    }
    let mut z = Mat::<f64>::from_fn(n, 1, |q, _| a_probe[order[q]]);
    factor.solve_in_place(z.as_mut());
    let err = (0..n).map(|q| (z[(q, 0)] - probe[order[q]]).abs()).fold(0.0, f64::max);
    err <= 1e-4 // NaN fails too
}

#[derive(Clone, Copy)]
enum Slot {
    Unknown(usize),
    Known(usize),
}

/// Where each of the `n` vertices goes: its index among the unknowns, or its
/// position in `known`.
fn split(n: usize, known: &[usize]) -> Result<Vec<Slot>, SolveError> {
    let mut slot = vec![Slot::Unknown(usize::MAX); n];
    for (k, &vtx) in known.iter().enumerate() {
        match slot.get(vtx) {
            None => return Err(SolveError::KnownOutOfRange { k, vtx, n }),
            Some(Slot::Known(_)) => return Err(SolveError::KnownRepeated { vtx }),
            Some(Slot::Unknown(_)) => slot[vtx] = Slot::Known(k),
        }
    }
    let mut next = 0;
    for s in &mut slot {
        if let Slot::Unknown(p) = s {
            *p = next;
            next += 1;
        }
    }
    Ok(slot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cotmatrix::tests::{grid, is_grid_boundary};
    use crate::{bilaplacian, cotmatrix, laplacian_coordinates};
    use caric_testkit::noise::signed_f64 as noise;

    fn from_dense(a: &[Vec<f64>]) -> SparseColMat<usize, f64> {
        let entries: Vec<_> = (0..a.len())
            .flat_map(|i| (0..a[i].len()).map(move |j| (i, j)))
            .filter(|&(i, j)| a[i][j] != 0.0)
            .map(|(i, j)| Triplet::new(i, j, a[i][j]))
            .collect();
        SparseColMat::try_new_from_triplets(a.len(), a[0].len(), &entries).unwrap()
    }

    fn scaled(a: &SparseColMat<usize, f64>, s: f64) -> SparseColMat<usize, f64> {
        let entries: Vec<_> = a
            .triplet_iter()
            .map(|t| Triplet::new(t.row, t.col, s * t.val))
            .collect();
        SparseColMat::try_new_from_triplets(a.nrows(), a.ncols(), &entries).unwrap()
    }

    /// Dense `A x = r` by Gaussian elimination with partial pivoting.
    fn dense_solve(mut a: Vec<Vec<f64>>, mut r: Vec<f64>) -> Vec<f64> {
        let n = r.len();
        for c in 0..n {
            let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs())).unwrap();
            a.swap(c, p);
            r.swap(c, p);
            let (pivot, below) = a.split_at_mut(c + 1);
            let pivot = &pivot[c];
            for (i, row) in below.iter_mut().enumerate() {
                let f = row[c] / pivot[c];
                for (x, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                    *x -= f * p;
                }
                r[c + 1 + i] -= f * r[c];
            }
        }
        let mut x = vec![0.0; n];
        for i in (0..n).rev() {
            x[i] = (r[i] - (i + 1..n).map(|j| a[i][j] * x[j]).sum::<f64>()) / a[i][i];
        }
        x
    }

    #[test]
    fn laplacian_editing_with_unchanged_coordinates_reproduces_the_mesh() {
        // λ = 1: target δ' = L x0 with the boundary anchored gives back x0.
        let (nx, ny) = (12, 10);
        let (x0, tri2vtx) = grid(nx, ny, |x, y| 0.8 * (0.5 * x).sin() * (0.3 * y).cos());
        let l = cotmatrix(&x0, &tri2vtx);
        let a = bilaplacian(&l).unwrap();
        let delta = laplacian_coordinates(&l, &x0);
        let b: Vec<[f64; 3]> = laplacian_coordinates(&l, &delta)
            .iter()
            .map(|v| v.map(|x| -x))
            .collect();
        let known: Vec<usize> = (0..x0.len()).filter(|&v| is_grid_boundary(v, nx, ny)).collect();
        let y: Vec<[f64; 3]> = known.iter().map(|&v| x0[v]).collect();
        let x = MinQuadWithFixed::precompute(&a, &known).unwrap().solve(&b, &y).unwrap();
        for (p, q) in x.iter().zip(&x0) {
            for d in 0..3 {
                assert!((p[d] - q[d]).abs() < 1e-9, "{p:?} != {q:?}");
            }
        }
    }

    #[test]
    fn harmonic_interpolation_of_linear_boundary_values_is_linear() {
        let (nx, ny) = (9, 7);
        let (mut vtx2xyz, tri2vtx) = grid(nx, ny, |_, _| 0.0);
        for (v, p) in vtx2xyz.iter_mut().enumerate() {
            if !is_grid_boundary(v, nx, ny) {
                p[0] += 0.25 * (v as f64 * 0.9).sin();
                p[1] += 0.25 * (v as f64 * 1.7).cos();
            }
        }
        let f = |p: [f64; 3]| 2.0 * p[0] - 3.0 * p[1] + 1.0;
        let a = scaled(&cotmatrix(&vtx2xyz, &tri2vtx), -1.0);
        let known: Vec<usize> = (0..vtx2xyz.len()).filter(|&v| is_grid_boundary(v, nx, ny)).collect();
        let y: Vec<[f64; 1]> = known.iter().map(|&v| [f(vtx2xyz[v])]).collect();
        let x = MinQuadWithFixed::precompute(&a, &known)
            .unwrap()
            .solve(&vec![[0.0]; vtx2xyz.len()], &y)
            .unwrap();
        for (v, p) in vtx2xyz.iter().enumerate() {
            assert!((x[v][0] - f(*p)).abs() < 1e-10, "vertex {v}: {} != {}", x[v][0], f(*p));
        }
    }

    #[test]
    fn one_dimensional_poisson_matches_the_parabola() {
        // A = tridiag(−1, 2, −1)/h², b = −1: the minimiser solves −x'' = 1,
        // and second differences are exact on x(t) = t(1−t)/2 + 3 + 2t.
        let n: usize = 11;
        let h = 1.0 / (n - 1) as f64;
        let stencil = |i: usize, j: usize| match i.abs_diff(j) {
            0 => 2.0,
            1 => -1.0,
            _ => 0.0,
        };
        let dense: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| stencil(i, j) / (h * h)).collect())
            .collect();
        let exact = |t: f64| t * (1.0 - t) / 2.0 + 3.0 + 2.0 * t;
        let solver = MinQuadWithFixed::precompute(&from_dense(&dense), &[n - 1, 0]).unwrap();
        let x = solver.solve(&vec![[-1.0]; n], &[[exact(1.0)], [exact(0.0)]]).unwrap();
        for (i, xi) in x.iter().enumerate() {
            assert!((xi[0] - exact(i as f64 * h)).abs() < 1e-12);
        }
    }

    #[test]
    fn matches_a_dense_solve_on_a_random_spd_problem() {
        let n = 30;
        let mut rnd = noise(0x9e37_79b9_7f4a_7c15);
        // A = BᵀB + I with a sparse B, so A is SPD with a sparse pattern.
        let b_mat: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..n)
                    .map(|_| rnd())
                    .map(|x| if x.abs() < 0.15 { 7.0 * x } else { 0.0 })
                    .collect()
            })
            .collect();
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).map(|k| b_mat[k][i] * b_mat[k][j]).sum::<f64>() + if i == j { 1.0 } else { 0.0 })
                    .collect()
            })
            .collect();
        let known = [17, 3, 25, 8, 11, 29, 0];
        let b: Vec<[f64; 2]> = (0..n).map(|_| [rnd(), rnd()]).collect();
        let y: Vec<[f64; 2]> = known.iter().map(|_| [rnd(), rnd()]).collect();
        // Both layouts of the factor (the supernodal one is a real one here:
        // faer is told to make supernodes).
        for layout in [Cholesky::Columns, Cholesky::Supernodal] {
            let x = MinQuadWithFixed::precompute_with(&from_dense(&a), &known, layout)
                .unwrap()
                .solve(&b, &y)
                .unwrap();
            assert_matches_dense(&a, &known, &b, &y, &x);
        }
        let x = MinQuadWithFixed::precompute(&from_dense(&a), &known)
            .unwrap()
            .solve(&b, &y)
            .unwrap();

        // Only the symmetric part matters: moving weight between a_ij and
        // a_ji changes nothing.
        let mut skewed = a.clone();
        for i in 0..n {
            for j in 0..i {
                skewed[i][j] += 0.3 * a[i][j] + 0.1;
                skewed[j][i] -= 0.3 * a[i][j] + 0.1;
            }
        }
        let x2 = MinQuadWithFixed::precompute(&from_dense(&skewed), &known)
            .unwrap()
            .solve(&b, &y)
            .unwrap();
        for (p, q) in x.iter().zip(&x2) {
            assert!((p[0] - q[0]).abs() < 1e-10 && (p[1] - q[1]).abs() < 1e-10);
        }
    }

    /// `x` is the minimiser for dense `a`, `b` and `y` on `known`, by a dense
    /// solve of the unknowns' system.
    fn assert_matches_dense(a: &[Vec<f64>], known: &[usize], b: &[[f64; 2]], y: &[[f64; 2]], x: &[[f64; 2]]) {
        let n = a.len();
        let unknown: Vec<usize> = (0..n).filter(|v| !known.contains(v)).collect();
        let a_uu: Vec<Vec<f64>> = unknown
            .iter()
            .map(|&i| unknown.iter().map(|&j| a[i][j]).collect())
            .collect();
        for d in 0..2 {
            let r: Vec<f64> = unknown
                .iter()
                .map(|&i| -(b[i][d] + known.iter().zip(y).map(|(&k, yk)| a[i][k] * yk[d]).sum::<f64>()))
                .collect();
            let x_u = dense_solve(a_uu.clone(), r);
            for (p, &v) in unknown.iter().enumerate() {
                assert!((x[v][d] - x_u[p]).abs() < 1e-10, "{} != {}", x[v][d], x_u[p]);
            }
        }
        for (&k, yk) in known.iter().zip(y) {
            assert_eq!(x[k], *yk);
        }
    }

    #[test]
    fn an_unanchored_component_is_singular_not_garbage() {
        // Two copies of a grid, anchors on the first one's boundary only: the
        // second copy's block is singular, though its pivots round positive.
        for (nx, ny) in [(4, 4), (9, 7), (20, 20), (50, 40)] {
            let (mut vtx2xyz, mut tri2vtx) = grid(nx, ny, |x, y| 0.1 * (x * y).sin());
            let n = vtx2xyz.len();
            vtx2xyz.extend(vtx2xyz.clone().iter().map(|p| [p[0] + 100.0, p[1], p[2]]));
            tri2vtx.extend(tri2vtx.clone().iter().map(|t| t.map(|v| v + n)));
            let l = cotmatrix(&vtx2xyz, &tri2vtx);
            let first: Vec<usize> = (0..n).filter(|&v| is_grid_boundary(v, nx, ny)).collect();
            let both: Vec<usize> = first.iter().flat_map(|&v| [v, v + n]).collect();
            for a in [scaled(&l, -1.0), bilaplacian(&l).unwrap()] {
                assert_eq!(
                    MinQuadWithFixed::precompute(&a, &first).unwrap_err(),
                    SolveError::NotPositiveDefinite
                );
                assert!(MinQuadWithFixed::precompute(&a, &both).is_ok());
            }
        }
    }

    #[test]
    fn all_known_or_none_known() {
        let a = from_dense(&[vec![2.0, 0.0], vec![0.0, 4.0]]);
        let all = MinQuadWithFixed::precompute(&a, &[1, 0]).unwrap();
        assert_eq!(all.solve(&[[5.0], [6.0]], &[[1.0], [2.0]]).unwrap(), vec![[2.0], [1.0]]);
        // Nothing known: A x = −b.
        let none = MinQuadWithFixed::precompute(&a, &[])
            .unwrap()
            .solve(&[[-2.0], [8.0]], &[])
            .unwrap();
        assert!(
            (none[0][0] - 1.0).abs() < 1e-15 && (none[1][0] + 2.0).abs() < 1e-15,
            "{none:?}"
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let (vtx2xyz, tri2vtx) = grid(4, 4, |_, _| 0.0);
        let l = cotmatrix(&vtx2xyz, &tri2vtx);
        let rect = SparseColMat::<usize, f64>::try_new_from_triplets(3, 4, &[Triplet::new(0, 0, 1.0)]).unwrap();
        assert_eq!(
            MinQuadWithFixed::precompute(&rect, &[]).unwrap_err(),
            SolveError::NotSquare { nrows: 3, ncols: 4 }
        );
        assert_eq!(
            MinQuadWithFixed::precompute(&l, &[0, 16]).unwrap_err(),
            SolveError::KnownOutOfRange { k: 1, vtx: 16, n: 16 }
        );
        assert_eq!(
            MinQuadWithFixed::precompute(&l, &[3, 0, 3]).unwrap_err(),
            SolveError::KnownRepeated { vtx: 3 }
        );
        // L itself is negative definite on the interior: the sign is wrong.
        let known: Vec<usize> = (0..16).filter(|&v| is_grid_boundary(v, 4, 4)).collect();
        assert_eq!(
            MinQuadWithFixed::precompute(&l, &known).unwrap_err(),
            SolveError::NotPositiveDefinite
        );
        // A vertex in no triangle has an empty row: singular, not a panic.
        let mut with_isolated = vtx2xyz.clone();
        with_isolated.push([9.0, 9.0, 0.0]);
        let l_iso = scaled(&cotmatrix(&with_isolated, &tri2vtx), -1.0);
        assert_eq!(
            MinQuadWithFixed::precompute(&l_iso, &known).unwrap_err(),
            SolveError::NotPositiveDefinite
        );
        let nan = from_dense(&[vec![f64::NAN, 0.0], vec![0.0, 1.0]]);
        assert_eq!(
            MinQuadWithFixed::precompute(&nan, &[]).unwrap_err(),
            SolveError::NotPositiveDefinite
        );

        let solver = MinQuadWithFixed::precompute(&scaled(&l, -1.0), &known).unwrap();
        let y = vec![[0.0; 3]; known.len()];
        assert_eq!(
            solver.solve(&[[0.0; 3]; 15], &y).unwrap_err(),
            SolveError::BLength { got: 15, expected: 16 }
        );
        assert_eq!(
            solver.solve(&[[0.0; 3]; 16], &y[1..]).unwrap_err(),
            SolveError::YLength { got: 11, expected: 12 }
        );
        assert!(
            SolveError::NotPositiveDefinite
                .to_string()
                .contains("positive definite")
        );
    }
}
