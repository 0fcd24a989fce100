//! The cotangent Laplacian of a triangle mesh.

use faer::sparse::{SparseColMat, SparseColMatRef, Triplet};

/// The cotangent Laplacian `L: #V×#V` of `vtx2xyz: #V×3`, `tri2vtx: #F×3`:
/// `L_ij = ½(cot α_ij + cot β_ij)` over the angles opposite edge `ij` (one
/// term on a boundary edge), `L_ii = −Σ_{j≠i} L_ij`. Symmetric, negative
/// semi-definite, rows summing to zero (libigl's sign convention).
///
/// A triangle whose area is lost in rounding has no meaningful angles and
/// contributes zeros, never NaN or infinity. Its entries are still stored, so
/// the sparsity pattern depends on `tri2vtx` alone and a symbolic
/// factorization can be reused across geometries. Vertex indices must be
/// `< #V` (panics otherwise).
pub fn cotmatrix(vtx2xyz: &[[f64; 3]], tri2vtx: &[[usize; 3]]) -> SparseColMat<usize, f64> {
    let n = vtx2xyz.len();
    let mut entries = Vec::with_capacity(tri2vtx.len() * 12);
    for tri in tri2vtx {
        let cots = corner_cotangents(tri.map(|v| vtx2xyz[v]));
        for k in 0..3 {
            // Corner k is opposite the edge between corners k+1 and k+2.
            let (i, j) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
            let w = 0.5 * cots[k];
            entries.push(Triplet::new(i, j, w));
            entries.push(Triplet::new(j, i, w));
            entries.push(Triplet::new(i, i, -w));
            entries.push(Triplet::new(j, j, -w));
        }
    }
    SparseColMat::try_new_from_triplets(n, n, &entries).expect("cotmatrix: vertex index out of range")
}

/// The Laplacian coordinates `δ = L·X: #V×D` of `X: #V×D` (usually
/// `vtx2xyz`), the quantity Laplacian editing preserves.
pub fn laplacian_coordinates<const D: usize>(l: &SparseColMat<usize, f64>, x: &[[f64; D]]) -> Vec<[f64; D]> {
    sparse_times_dense(l.as_ref(), x)
}

/// `A·X: #rows×D` for a sparse `A: #rows×#cols` and `X: #cols×D`.
pub(crate) fn sparse_times_dense<const D: usize>(a: SparseColMatRef<'_, usize, f64>, x: &[[f64; D]]) -> Vec<[f64; D]> {
    assert_eq!(a.ncols(), x.len(), "X has the wrong number of rows");
    let mut out = vec![[0.0; D]; a.nrows()];
    for (j, xj) in x.iter().enumerate() {
        for (&i, &w) in a.row_idx_of_col_raw(j).iter().zip(a.val_of_col(j)) {
            for d in 0..D {
                out[i][d] += w * xj[d];
            }
        }
    }
    out
}

/// `cot` of the angle at each corner of a triangle, or zeros if it is
/// degenerate.
pub(crate) fn corner_cotangents(p: [[f64; 3]; 3]) -> [f64; 3] {
    let e = [0, 1, 2].map(|k| sub(p[(k + 2) % 3], p[(k + 1) % 3])); // e[k] is opposite corner k
    let dblarea = norm(cross(e[1], e[2]));
    let sq = e.map(|v| dot(v, v));
    // Relative threshold: an area at the level of rounding in the edge
    // lengths gives cotangents that are pure noise. Also rejects NaN.
    if !(dblarea.is_finite() && dblarea > f64::EPSILON * (sq[0] + sq[1] + sq[2])) {
        return [0.0; 3];
    }
    // cot at corner k = (|e_{k+1}|² + |e_{k+2}|² − |e_k|²) / (4·area).
    [0, 1, 2].map(|k| (sq[(k + 1) % 3] + sq[(k + 2) % 3] - sq[k]) / (2.0 * dblarea))
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An `nx × ny` vertex grid on `[0, nx−1] × [0, ny−1]` at height
    /// `z(x, y)`, each cell split along the diagonal from its lower-left
    /// corner, counter-clockwise.
    pub(crate) fn grid(nx: usize, ny: usize, z: impl Fn(f64, f64) -> f64) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let vtx2xyz = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i as f64, j as f64)))
            .map(|(x, y)| [x, y, z(x, y)])
            .collect();
        (vtx2xyz, crate::grid_tri2vtx(nx, ny))
    }

    pub(crate) fn is_grid_boundary(v: usize, nx: usize, ny: usize) -> bool {
        let (i, j) = (v % nx, v / nx);
        i == 0 || j == 0 || i == nx - 1 || j == ny - 1
    }

    fn dense(l: &SparseColMat<usize, f64>) -> Vec<Vec<f64>> {
        let mut out = vec![vec![0.0; l.ncols()]; l.nrows()];
        for t in l.triplet_iter() {
            out[t.row][t.col] += *t.val;
        }
        out
    }

    fn assert_close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn right_triangle_matches_hand_computed_cotangents() {
        // Right angle at 0, 45° at 1 and 2 (cot 0 and cot 1).
        let l = dense(&cotmatrix(
            &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            &[[0, 1, 2]],
        ));
        let expected = [[-1.0, 0.5, 0.5], [0.5, -0.5, 0.0], [0.5, 0.0, -0.5]];
        for i in 0..3 {
            for j in 0..3 {
                assert_close(l[i][j], expected[i][j]);
            }
        }
    }

    #[test]
    fn regular_tetrahedron_has_equal_weights() {
        // Every edge is opposite two 60° angles: L_ij = cot 60° = 1/√3.
        let vtx2xyz = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]];
        let tri2vtx = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
        let l = dense(&cotmatrix(&vtx2xyz, &tri2vtx));
        let w = 1.0 / 3f64.sqrt();
        for (i, row) in l.iter().enumerate() {
            for (j, &lij) in row.iter().enumerate() {
                assert_close(lij, if i == j { -3.0 * w } else { w });
            }
        }
    }

    #[test]
    fn flat_grid_is_the_five_point_stencil() {
        // On a unit grid the diagonals are opposite right angles (weight 0)
        // and the axis edges opposite two 45° angles (weight 1).
        let (vtx2xyz, tri2vtx) = grid(4, 4, |_, _| 0.0);
        let l = dense(&cotmatrix(&vtx2xyz, &tri2vtx));
        let v = 5; // interior vertex (1, 1)
        for (j, &w) in l[v].iter().enumerate() {
            let expected = match j {
                5 => -4.0,
                4 | 6 | 1 | 9 => 1.0,
                _ => 0.0,
            };
            assert_close(w, expected);
        }
        // Corner 0 touches two triangles, with right angles at 1 and 4; each
        // axis edge keeps a single cot 45° term.
        assert_close(l[0][1], 0.5);
        assert_close(l[0][4], 0.5);
        assert_close(l[0][5], 0.0);
        assert_close(l[0][0], -1.0);
    }

    #[test]
    fn symmetric_rows_sum_to_zero_negative_diagonal() {
        let (vtx2xyz, tri2vtx) = grid(6, 5, |x, y| (0.7 * x).sin() * (0.4 * y).cos() + 0.1 * x * y);
        let l = dense(&cotmatrix(&vtx2xyz, &tri2vtx));
        for (i, row) in l.iter().enumerate() {
            assert!(row[i] < 0.0);
            assert!(row.iter().sum::<f64>().abs() < 1e-12);
            for (j, &lij) in row.iter().enumerate() {
                assert_eq!(lij, l[j][i]);
            }
        }
        // Negative semi-definite: xᵀLx = −∫|∇x|² ≤ 0 for the piecewise-linear
        // x, whatever the signs of the weights; check on a few vectors.
        for s in 1..4 {
            let x: Vec<f64> = (0..l.len()).map(|i| ((i * s) as f64 * 0.37).sin()).collect();
            let q: f64 = (0..l.len())
                .map(|i| x[i] * (0..l.len()).map(|j| l[i][j] * x[j]).sum::<f64>())
                .sum();
            assert!(q < 0.0);
        }
    }

    #[test]
    fn linear_precision_on_a_flat_irregular_grid() {
        // Jitter the interior of a planar grid; L·x and L·y vanish at interior
        // vertices (the cotangent Laplacian is exact for linear functions).
        let (nx, ny) = (7, 6);
        let (mut vtx2xyz, tri2vtx) = grid(nx, ny, |_, _| 0.0);
        for (v, p) in vtx2xyz.iter_mut().enumerate() {
            if !is_grid_boundary(v, nx, ny) {
                p[0] += 0.2 * (v as f64 * 1.3).sin();
                p[1] += 0.2 * (v as f64 * 2.1).cos();
            }
        }
        // Rotate the plane out of z = 0 so all three coordinates are linear.
        let (c, s) = (0.6f64, 0.8f64);
        let vtx2xyz: Vec<[f64; 3]> = vtx2xyz.iter().map(|p| [p[0], c * p[1], s * p[1]]).collect();
        let l = cotmatrix(&vtx2xyz, &tri2vtx);
        let delta = laplacian_coordinates(&l, &vtx2xyz);
        for (v, d) in delta.iter().enumerate() {
            if !is_grid_boundary(v, nx, ny) {
                assert!(d.iter().all(|x| x.abs() < 1e-12), "vertex {v}: {d:?}");
            }
        }
        // At a boundary corner δ = Σ w_j (p_j − p_i) points into the patch.
        assert!(delta[0][0] > 0.1 && delta[0][1] > 0.1, "{:?}", delta[0]);
    }

    #[test]
    fn degenerate_triangles_contribute_zeros() {
        // Triangle 1 is collinear, triangle 2 has a repeated position.
        let vtx2xyz = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let tri2vtx = [[0, 1, 2], [0, 1, 3], [2, 4, 1]];
        let l = cotmatrix(&vtx2xyz, &tri2vtx);
        assert!(l.val().iter().all(|x| x.is_finite()));
        let d = dense(&l);
        // Edge 0-1 keeps only the right triangle's cot 45° term.
        assert_close(d[0][1], 0.5);
        assert_close(d[0][0], -1.0);
        assert!(d[3].iter().chain(&d[4]).all(|&x| x == 0.0));
        // The pattern still has the degenerate triangles' edges.
        assert!(l.row_idx_of_col_raw(3).contains(&0));
    }
}
