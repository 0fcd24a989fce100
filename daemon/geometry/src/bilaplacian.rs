//! The quadratic form of Laplacian least squares.

use faer::Par;
use faer::sparse::SparseColMat;
use faer::sparse::linalg::matmul::sparse_sparse_matmul;

/// `LᵀL = L·L` for a symmetric Laplacian `l: #V×#V` (such as
/// [`crate::cotmatrix`]): the matrix of ‖L x − δ‖², whose minimiser with
/// anchors fixed is Laplacian editing's solve. `None` only if memory runs out.
///
/// Unweighted rather than per area (`Lᵀ M⁻¹ L`): on the fitted faces a bump
/// of λ on the nose moved far regions by 28 % of the nose's own displacement
/// this way and by 40 % with the mass weighting (tests/caric_recon.rs).
pub fn bilaplacian(l: &SparseColMat<usize, f64>) -> Option<SparseColMat<usize, f64>> {
    sparse_sparse_matmul(l.as_ref(), l.as_ref(), 1.0, Par::Seq).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{cotmatrix, laplacian_coordinates};

    #[test]
    fn applying_it_equals_applying_the_laplacian_twice() {
        let v = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.2],
            [0.0, 1.0, -0.1],
            [1.0, 1.2, 0.3],
            [2.0, 0.5, 0.0],
        ];
        let t = [[0, 1, 2], [1, 3, 2], [1, 4, 3]];
        let l = cotmatrix(&v, &t);
        let a = bilaplacian(&l).unwrap();
        let twice = laplacian_coordinates(&l, &laplacian_coordinates(&l, &v));
        let once = laplacian_coordinates(&a, &v);
        for (p, q) in twice.iter().zip(&once) {
            for k in 0..3 {
                assert!((p[k] - q[k]).abs() < 1e-12);
            }
        }
    }
}
