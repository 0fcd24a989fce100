//! Euler characteristic χ = V − E + F.

use crate::EdgeTopology;

/// χ of a mesh with `num_vtx` vertices and `tri2vtx: #F×3`; for a connected
/// orientable surface of genus g with b boundary loops, χ = 2 − 2g − b.
pub fn euler_characteristic(num_vtx: usize, tri2vtx: &[[usize; 3]], topo: &EdgeTopology) -> i64 {
    num_vtx as i64 - topo.num_edges() as i64 + tri2vtx.len() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_is_a_sphere_and_a_single_triangle_a_disc() {
        let tet = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];
        let topo = EdgeTopology::new(&tet, 4).unwrap();
        assert_eq!(euler_characteristic(4, &tet, &topo), 2);
        let tri = [[0, 1, 2]];
        assert_eq!(euler_characteristic(3, &tri, &EdgeTopology::new(&tri, 3).unwrap()), 1);
    }
}
