//! The triangles of a regular vertex grid.

/// `tri2vtx: #(2(nx−1)(ny−1))×3` over an `nx × ny` grid of vertices numbered
/// row by row (`v = j·nx + i`), each cell split along the diagonal from its
/// first corner, counter-clockwise when rows run along +y in a y-up frame
/// (clockwise on screen, y down).
pub fn grid_tri2vtx(nx: usize, ny: usize) -> Vec<[usize; 3]> {
    let mut tri2vtx = Vec::with_capacity(2 * nx.saturating_sub(1) * ny.saturating_sub(1));
    for j in 0..ny.saturating_sub(1) {
        for i in 0..nx.saturating_sub(1) {
            let v = j * nx + i;
            tri2vtx.push([v, v + 1, v + nx + 1]);
            tri2vtx.push([v, v + nx + 1, v + nx]);
        }
    }
    tri2vtx
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EdgeTopology, boundary_loops, euler_characteristic, is_consistently_oriented};

    #[test]
    fn a_grid_is_an_oriented_disc() {
        let t = grid_tri2vtx(5, 4);
        assert_eq!(t.len(), 2 * 4 * 3);
        let topo = EdgeTopology::new(&t, 20).unwrap();
        assert_eq!(euler_characteristic(20, &t, &topo), 1);
        assert!(is_consistently_oriented(&t));
        assert_eq!(boundary_loops(&t, &topo)[0].len(), 2 * (5 + 4) - 4);
        assert!(grid_tri2vtx(1, 7).is_empty());
    }
}
