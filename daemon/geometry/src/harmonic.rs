//! Harmonic interpolation (libigl's `harmonic`): values given at some
//! vertices extended over the rest of the mesh as smoothly as the mesh
//! allows, by minimizing the Dirichlet energy (k = 1) or the Laplacian
//! energy (k = 2) with the cotangent Laplacian.

use faer::Par;
use faer::sparse::linalg::matmul::sparse_sparse_matmul;
use faer::sparse::{SparseColMat, Triplet};

use crate::{MinQuadWithFixed, SolveError, cotmatrix, massmatrix_barycentric};

/// How smooth [`harmonic`]'s interpolation is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Harmonic {
    /// `min ½ xᵀ(−L)x`: continuous, but with a cusp at an isolated known
    /// vertex (a tent around a point handle).
    K1,
    /// `min ½ xᵀ L M⁻¹ L x` (M the barycentric mass matrix): smooth through
    /// isolated known vertices, a bump rather than a tent.
    K2,
}

/// `#V×D` values on `vtx2xyz: #V×3`, `tri2vtx: #F×3` that equal `values:
/// #K×D` at `known: #K` (distinct vertices) and are `k`-harmonic elsewhere.
/// Every vertex must be connected to a known one (an error otherwise: the
/// system is singular).
pub fn harmonic<const D: usize>(
    vtx2xyz: &[[f64; 3]],
    tri2vtx: &[[usize; 3]],
    known: &[usize],
    values: &[[f64; D]],
    k: Harmonic,
) -> Result<Vec<[f64; D]>, SolveError> {
    let l = cotmatrix(vtx2xyz, tri2vtx);
    let factorization = |e: &dyn std::fmt::Debug| SolveError::Factorization(format!("{e:?}"));
    let a = match k {
        Harmonic::K1 => {
            let minus: Vec<Triplet<usize, usize, f64>> =
                l.triplet_iter().map(|t| Triplet::new(t.row, t.col, -t.val)).collect();
            SparseColMat::try_new_from_triplets(l.nrows(), l.ncols(), &minus).map_err(|e| factorization(&e))?
        }
        Harmonic::K2 => {
            // L·M⁻¹·L: the rows of L scaled by 1/mass, then times L. A
            // vertex in no triangle has no mass and no Laplacian row: it
            // stays unconnected (and is refused unless known).
            let mass = massmatrix_barycentric(vtx2xyz, tri2vtx);
            let scaled: Vec<Triplet<usize, usize, f64>> = l
                .triplet_iter()
                .filter(|t| mass[t.row] > 0.0)
                .map(|t| Triplet::new(t.row, t.col, t.val / mass[t.row]))
                .collect();
            let m_inv_l =
                SparseColMat::try_new_from_triplets(l.nrows(), l.ncols(), &scaled).map_err(|e| factorization(&e))?;
            sparse_sparse_matmul(l.as_ref(), m_inv_l.as_ref(), 1.0, Par::Seq).map_err(|e| factorization(&e))?
        }
    };
    MinQuadWithFixed::precompute(&a, known)?.solve(&vec![[0.0; D]; vtx2xyz.len()], values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid_tri2vtx;

    #[test]
    fn a_linear_field_given_on_the_border_is_reproduced_inside() {
        let (nx, ny) = (8, 6);
        let vtx2xyz: Vec<[f64; 3]> = (0..nx * ny)
            .map(|v| [(v % nx) as f64 * 1.5, (v / nx) as f64, 0.0])
            .collect();
        let tri2vtx = grid_tri2vtx(nx, ny);
        let border: Vec<usize> = (0..nx * ny)
            .filter(|&v| v % nx == 0 || v % nx == nx - 1 || v / nx == 0 || v / nx == ny - 1)
            .collect();
        let f = |p: [f64; 3]| [p[0] - 2.0 * p[1], 3.0];
        let values: Vec<[f64; 2]> = border.iter().map(|&v| f(vtx2xyz[v])).collect();
        let x = harmonic(&vtx2xyz, &tri2vtx, &border, &values, Harmonic::K1).unwrap();
        for (v, p) in vtx2xyz.iter().enumerate() {
            let want = f(*p);
            assert!(
                (x[v][0] - want[0]).abs() < 1e-9 && (x[v][1] - 3.0).abs() < 1e-9,
                "{v}: {:?}",
                x[v]
            );
        }
        // k = 2 needs two rings known to pin a linear field (the Laplacian
        // of the outer ring's rows is one-sided).
        let rings: Vec<usize> = (0..nx * ny)
            .filter(|&v| {
                let (i, j) = (v % nx, v / nx);
                i <= 1 || j <= 1 || i + 2 >= nx || j + 2 >= ny
            })
            .collect();
        let values: Vec<[f64; 2]> = rings.iter().map(|&v| f(vtx2xyz[v])).collect();
        let x = harmonic(&vtx2xyz, &tri2vtx, &rings, &values, Harmonic::K2).unwrap();
        for (v, p) in vtx2xyz.iter().enumerate() {
            assert!((x[v][0] - f(*p)[0]).abs() < 1e-9, "{v}: {:?}", x[v]);
        }
    }

    #[test]
    fn a_point_handle_is_a_tent_for_k1_and_a_bump_for_k2() {
        // One interior vertex at 1, the border at 0: around the handle the
        // k = 1 field falls off steeply (a cusp), the k = 2 one stays near
        // its top.
        let n = 21;
        let vtx2xyz: Vec<[f64; 3]> = (0..n * n).map(|v| [(v % n) as f64, (v / n) as f64, 0.0]).collect();
        let tri2vtx = grid_tri2vtx(n, n);
        let centre = n * (n / 2) + n / 2;
        let mut known: Vec<usize> = (0..n * n)
            .filter(|&v| v % n == 0 || v % n == n - 1 || v / n == 0 || v / n == n - 1)
            .collect();
        let mut values = vec![[0.0]; known.len()];
        known.push(centre);
        values.push([1.0]);
        let ring = [centre - 1, centre + 1, centre - n, centre + n];
        let mean = |k| {
            let x = harmonic(&vtx2xyz, &tri2vtx, &known, &values, k).unwrap();
            ring.iter().map(|&v| x[v][0]).sum::<f64>() / 4.0
        };
        let (k1, k2) = (mean(Harmonic::K1), mean(Harmonic::K2));
        assert!(k1 < 0.8 && k2 > 0.9, "next to the handle: k1 {k1}, k2 {k2}");
    }

    #[test]
    fn a_vertex_cut_off_from_every_known_one_is_an_error() {
        let vtx2xyz = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 5.0, 0.0]];
        for k in [Harmonic::K1, Harmonic::K2] {
            assert!(harmonic(&vtx2xyz, &[[0, 1, 2]], &[0], &[[1.0]], k).is_err());
        }
    }
}
