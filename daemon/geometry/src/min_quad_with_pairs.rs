//! A constrained quadratic with penalties on pairs' differences, any of
//! which a solve may leave out without another factorization.

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use std::sync::OnceLock;

use crate::min_quad_with_fixed::{MinQuadWithFixed, SolveError};

/// Minimises `½ xᵀAx + xᵀb + ½w·Σ_p ‖x_u − x_l − g_p‖²` over `x: #V×D`
/// with `x[known[k]] = y[k]`, for pairs `p = (u, l)` of unknown vertices
/// and their targets `g_p` (a pair held at a gap), the pairs in groups,
/// where each solve may release any of the groups (their terms left out).
///
/// One factorization, of `A + w·C Cᵀ` (`C: #V×#P`, column `p` the
/// difference `e_u − e_l`); a release is the Woodbury identity on the
/// released pairs' low-rank part: with `Z = (A + wCCᵀ)_uu⁻¹ C`, `x = x_h +
/// Z_R (I/w − C_Rᵀ Z_R)⁻¹ C_Rᵀ x_h` where `x_h` is the held system's
/// minimiser without the released targets. A group's columns of `Z` are
/// made the first time it is released (a solve per [`Z_COLUMNS`] pairs),
/// so that nothing is paid for groups never released. The small matrix is
/// positive definite whenever `A_uu` is.
#[derive(Debug)]
pub struct MinQuadWithPairs {
    held: MinQuadWithFixed,
    num_vtx: usize,
    /// `#G`: each group's pairs, `#P_g×2`.
    groups: Vec<Vec<[usize; 2]>>,
    weight: f64,
    /// `#G`: the group's columns of `Z`, `#P_g×#V` (zero at the known
    /// vertices), once released.
    z: Vec<OnceLock<Vec<Vec<f64>>>>,
}

/// Right-hand sides per solve while `Z` is made: a batch costs little more
/// than one column through the factor.
const Z_COLUMNS: usize = 16;

impl MinQuadWithPairs {
    /// Factorizes `a: #V×#V` with the penalty on the pairs of `groups` at
    /// `weight`, `known` fixed. A pair may not touch a known vertex.
    pub fn precompute(
        a: &SparseColMat<usize, f64>,
        known: &[usize],
        groups: &[Vec<[usize; 2]>],
        weight: f64,
    ) -> Result<Self, SolveError> {
        let n = a.nrows();
        let pairs = groups.iter().flatten();
        if let Some(&vtx) = pairs.clone().flatten().find(|&&v| v >= n || known.contains(&v)) {
            return Err(SolveError::PairNotUnknown { vtx });
        }
        let mut entries: Vec<Triplet<usize, usize, f64>> =
            a.triplet_iter().map(|t| Triplet::new(t.row, t.col, *t.val)).collect();
        for &[u, l] in pairs {
            entries.extend([
                Triplet::new(u, u, weight),
                Triplet::new(l, l, weight),
                Triplet::new(u, l, -weight),
                Triplet::new(l, u, -weight),
            ]);
        }
        let penalized = SparseColMat::try_new_from_triplets(n, a.ncols(), &entries)
            .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        Ok(Self {
            held: MinQuadWithFixed::precompute(&penalized, known)?,
            num_vtx: n,
            groups: groups.to_vec(),
            weight,
            z: groups.iter().map(|_| OnceLock::new()).collect(),
        })
    }

    /// How many pairs the groups hold.
    pub fn num_pairs(&self) -> usize {
        self.groups.iter().map(Vec::len).sum()
    }

    /// The groups' pairs in order (the order of [`MinQuadWithPairs::solve`]'s
    /// gaps).
    pub fn pairs(&self) -> impl Iterator<Item = [usize; 2]> + '_ {
        self.groups.iter().flatten().copied()
    }

    /// Group `g`'s columns of `Z`, made on first use.
    fn z(&self, g: usize) -> Result<&[Vec<f64>], SolveError> {
        if let Some(z) = self.z[g].get() {
            return Ok(z);
        }
        // The minimiser for b = −c is A_uu⁻¹ c.
        let zeros = vec![[0.0; Z_COLUMNS]; self.held.num_known()];
        let mut z = Vec::with_capacity(self.groups[g].len());
        for batch in self.groups[g].chunks(Z_COLUMNS) {
            let mut b = vec![[0.0; Z_COLUMNS]; self.num_vtx];
            for (j, &[u, l]) in batch.iter().enumerate() {
                b[u][j] = -1.0;
                b[l][j] = 1.0;
            }
            let x = self.held.solve(&b, &zeros)?;
            z.extend((0..batch.len()).map(|j| x.iter().map(|v| v[j]).collect::<Vec<f64>>()));
        }
        Ok(self.z[g].get_or_init(|| z))
    }

    /// The minimiser `x: #V×D` for `b: #V×D`, known values `y: #K×D` and
    /// the pairs' targets `gaps: #P×D` (the groups' pairs in order), with
    /// the groups where `released: #G` is true left out.
    pub fn solve<const D: usize>(
        &self,
        mut b: Vec<[f64; D]>,
        y: &[[f64; D]],
        gaps: &[[f64; D]],
        released: &[bool],
    ) -> Result<Vec<[f64; D]>, SolveError> {
        if gaps.len() != self.num_pairs() {
            return Err(SolveError::PairsLength {
                got: gaps.len(),
                expected: self.num_pairs(),
            });
        }
        if released.len() != self.groups.len() {
            return Err(SolveError::GroupsLength {
                got: released.len(),
                expected: self.groups.len(),
            });
        }
        if b.len() != self.num_vtx {
            return Err(SolveError::BLength {
                got: b.len(),
                expected: self.num_vtx,
            });
        }
        // Each pair with its gap and group.
        let pairs = || {
            self.groups
                .iter()
                .enumerate()
                .flat_map(|(g, pairs)| pairs.iter().map(move |p| (g, *p)))
                .zip(gaps)
        };
        for ((_, [u, l]), gap) in pairs().filter(|((g, _), _)| !released[*g]) {
            for d in 0..D {
                b[u][d] -= self.weight * gap[d];
                b[l][d] += self.weight * gap[d];
            }
        }
        let mut x = self.held.solve(&b, y)?;
        // The released pairs and their columns of Z.
        let mut out: Vec<([usize; 2], &[f64])> = Vec::new();
        for (g, pairs) in self.groups.iter().enumerate().filter(|(g, _)| released[*g]) {
            let z = self.z(g)?;
            out.extend(pairs.iter().copied().zip(z.iter().map(Vec::as_slice)));
        }
        if out.is_empty() {
            return Ok(x);
        }
        let difference = |[u, l]: [usize; 2], v: &dyn Fn(usize) -> f64| v(u) - v(l);
        let capacitance = Mat::<f64>::from_fn(out.len(), out.len(), |i, j| {
            let c = difference(out[i].0, &|v| out[j].1[v]);
            if i == j { 1.0 / self.weight - c } else { -c }
        });
        let rhs = Mat::<f64>::from_fn(out.len(), D, |i, d| difference(out[i].0, &|v| x[v][d]));
        let coefficients = capacitance
            .llt(Side::Lower)
            .map_err(|_| SolveError::NotPositiveDefinite)?
            .solve(&rhs);
        for (i, (_, z)) in out.iter().enumerate() {
            for (xv, &zv) in x.iter_mut().zip(*z) {
                for d in 0..D {
                    xv[d] += zv * coefficients[(i, d)];
                }
            }
        }
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path graph's Laplacian squared, `n` vertices.
    fn path_bilaplacian(n: usize) -> SparseColMat<usize, f64> {
        let mut t = Vec::new();
        for i in 0..n - 1 {
            t.extend([
                Triplet::new(i, i, 1.0),
                Triplet::new(i + 1, i + 1, 1.0),
                Triplet::new(i, i + 1, -1.0),
                Triplet::new(i + 1, i, -1.0),
            ]);
        }
        let l = SparseColMat::try_new_from_triplets(n, n, &t).unwrap();
        l.as_ref() * l.as_ref()
    }

    /// The penalty on the `kept` pairs (and their gaps) folded into `a` and
    /// `b` by hand.
    fn direct(
        a: &SparseColMat<usize, f64>,
        b: &[[f64; 2]],
        known: &[usize],
        y: &[[f64; 2]],
        kept: &[([usize; 2], [f64; 2])],
        w: f64,
    ) -> Vec<[f64; 2]> {
        let mut t: Vec<Triplet<usize, usize, f64>> =
            a.triplet_iter().map(|t| Triplet::new(t.row, t.col, *t.val)).collect();
        let mut b = b.to_vec();
        for &([u, l], g) in kept {
            t.extend([
                Triplet::new(u, u, w),
                Triplet::new(l, l, w),
                Triplet::new(u, l, -w),
                Triplet::new(l, u, -w),
            ]);
            for d in 0..2 {
                b[u][d] -= w * g[d];
                b[l][d] += w * g[d];
            }
        }
        let m = SparseColMat::try_new_from_triplets(a.nrows(), a.ncols(), &t).unwrap();
        MinQuadWithFixed::precompute(&m, known).unwrap().solve(&b, y).unwrap()
    }

    #[test]
    fn any_release_is_the_system_without_those_pairs() {
        let n = 40;
        let a = path_bilaplacian(n);
        let known = [0, 1, 38, 39];
        let y = [[0.0, 1.0], [0.1, 1.0], [3.0, -2.0], [3.1, -2.0]];
        let b: Vec<[f64; 2]> = (0..n)
            .map(|i| [(i as f64 * 0.7).sin(), (i as f64 * 0.3).cos()])
            .collect();
        // Three groups: one pair, two pairs, and 20 (more than a batch of Z).
        let groups = vec![
            vec![[5, 30]],
            vec![[10, 25], [12, 13]],
            (0..20).map(|k| [4 + k, 35 - k / 4]).collect::<Vec<_>>(),
        ];
        let pairs: Vec<[usize; 2]> = groups.concat();
        let gaps: Vec<[f64; 2]> = (0..pairs.len())
            .map(|k| [0.1 * k as f64 - 0.5, 0.3 - 0.05 * k as f64])
            .collect();
        let group_of: Vec<usize> = groups.iter().enumerate().flat_map(|(g, p)| vec![g; p.len()]).collect();
        let w = 100.0;
        let solve = MinQuadWithPairs::precompute(&a, &known, &groups, w).unwrap();
        // Every combination, some twice (Z made once, then reused).
        for mask in [0u32, 1, 2, 4, 3, 5, 6, 7, 2, 0] {
            let released: Vec<bool> = (0..3).map(|g| mask & (1 << g) != 0).collect();
            let got = solve.solve(b.clone(), &y, &gaps, &released).unwrap();
            let kept: Vec<([usize; 2], [f64; 2])> = (0..pairs.len())
                .filter(|&p| !released[group_of[p]])
                .map(|p| (pairs[p], gaps[p]))
                .collect();
            let want = direct(&a, &b, &known, &y, &kept, w);
            let err = got
                .iter()
                .zip(&want)
                .flat_map(|(g, w)| [(g[0] - w[0]).abs(), (g[1] - w[1]).abs()])
                .fold(0.0, f64::max);
            let scale = want.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                err <= 1e-9 * scale,
                "released {released:?}: off by {err} (scale {scale})"
            );
        }
        // Held pairs meet their gaps closely at this weight; released ones need not.
        let held = solve.solve(b.clone(), &y, &gaps, &[false; 3]).unwrap();
        let [u, l] = pairs[1];
        assert!((held[u][0] - held[l][0] - gaps[1][0]).abs() < 0.05);
    }

    #[test]
    fn a_pair_on_a_known_vertex_is_refused() {
        let a = path_bilaplacian(10);
        let err = MinQuadWithPairs::precompute(&a, &[0, 9], &[vec![[0, 5]]], 1.0).unwrap_err();
        assert_eq!(err, SolveError::PairNotUnknown { vtx: 0 });
        let solve = MinQuadWithPairs::precompute(&a, &[0, 9], &[vec![[3, 5]]], 1.0).unwrap();
        let b = vec![[0.0]; 10];
        let y = [[0.0], [1.0]];
        assert!(matches!(
            solve.solve(b.clone(), &y, &[], &[false]),
            Err(SolveError::PairsLength { got: 0, expected: 1 })
        ));
        assert!(matches!(
            solve.solve(b.clone(), &y, &[[0.0]], &[]),
            Err(SolveError::GroupsLength { got: 0, expected: 1 })
        ));
    }
}
