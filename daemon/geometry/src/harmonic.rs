//! Harmonic interpolation (libigl's `harmonic`, k = 1): values given at some
//! vertices extended over the rest of the mesh as smoothly as the mesh
//! allows, by minimizing the Dirichlet energy with the cotangent Laplacian.

use faer::sparse::{SparseColMat, Triplet};

use crate::{MinQuadWithFixed, SolveError, cotmatrix};

/// `#V×D` values on `vtx2xyz: #V×3`, `tri2vtx: #F×3` that equal `values:
/// #K×D` at `known: #K` (distinct vertices) and are harmonic elsewhere
/// (`min ½ xᵀ(−L)x`). Every vertex must be connected to a known one (an
/// error otherwise: the system is singular).
pub fn harmonic<const D: usize>(
    vtx2xyz: &[[f64; 3]],
    tri2vtx: &[[usize; 3]],
    known: &[usize],
    values: &[[f64; D]],
) -> Result<Vec<[f64; D]>, SolveError> {
    let l = cotmatrix(vtx2xyz, tri2vtx);
    let minus: Vec<Triplet<usize, usize, f64>> = l.triplet_iter().map(|t| Triplet::new(t.row, t.col, -t.val)).collect();
    let a = SparseColMat::try_new_from_triplets(l.nrows(), l.ncols(), &minus)
        .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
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
        let x = harmonic(&vtx2xyz, &tri2vtx, &border, &values).unwrap();
        for (v, p) in vtx2xyz.iter().enumerate() {
            let want = f(*p);
            assert!(
                (x[v][0] - want[0]).abs() < 1e-9 && (x[v][1] - 3.0).abs() < 1e-9,
                "{v}: {:?}",
                x[v]
            );
        }
    }

    #[test]
    fn a_vertex_cut_off_from_every_known_one_is_an_error() {
        let vtx2xyz = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 5.0, 0.0]];
        assert!(harmonic(&vtx2xyz, &[[0, 1, 2]], &[0], &[[1.0]]).is_err());
    }
}
