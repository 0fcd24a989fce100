//! Lumped (diagonal) mass matrices of a triangle mesh.

use crate::cotmatrix::{cross, norm, sub};

/// The barycentric mass of each vertex of `vtx2xyz: #V×3`, `tri2vtx: #F×3`:
/// one third of the area of every incident triangle, `#V` (the diagonal of
/// libigl's `MASSMATRIX_TYPE_BARYCENTRIC`). Sums to the total area; a vertex
/// in no triangle has mass 0. Vertex indices must be `< #V` (panics otherwise).
pub fn massmatrix_barycentric(vtx2xyz: &[[f64; 3]], tri2vtx: &[[usize; 3]]) -> Vec<f64> {
    let mut mass = vec![0.0; vtx2xyz.len()];
    for &[a, b, c] in tri2vtx {
        let area = 0.5 * norm(cross(sub(vtx2xyz[b], vtx2xyz[a]), sub(vtx2xyz[c], vtx2xyz[a])));
        for v in [a, b, c] {
            mass[v] += area / 3.0;
        }
    }
    mass
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cotmatrix::tests::grid;

    #[test]
    fn single_triangle_splits_its_area_in_thirds() {
        let m = massmatrix_barycentric(
            &[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 2.0, 0.0], [9.0, 9.0, 9.0]],
            &[[0, 1, 2]],
        );
        assert_eq!(m, vec![1.0, 1.0, 1.0, 0.0]);
    }

    #[test]
    fn sums_to_total_area() {
        // A flat 5×4 unit grid has area 4·3; tilting it by 45° about the
        // x-axis stretches y by √2.
        let (vtx2xyz, tri2vtx) = grid(5, 4, |_, y| y);
        let m = massmatrix_barycentric(&vtx2xyz, &tri2vtx);
        assert!((m.iter().sum::<f64>() - 12.0 * 2f64.sqrt()).abs() < 1e-12);
        // An interior vertex touches six triangles of area √2/2.
        assert!((m[6] - 6.0 * 2f64.sqrt() / 2.0 / 3.0).abs() < 1e-12);
        // Corner 0 touches two.
        assert!((m[0] - 2.0 * 2f64.sqrt() / 2.0 / 3.0).abs() < 1e-12);
    }
}
