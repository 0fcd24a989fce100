//! Consistent orientation of a triangle mesh.

use std::collections::HashSet;

/// Whether no directed edge of `tri2vtx: #F×3` occurs twice, i.e. every pair
/// of neighbouring triangles traverses their shared edge in opposite
/// directions (the mesh is consistently oriented).
pub fn is_consistently_oriented(tri2vtx: &[[usize; 3]]) -> bool {
    let mut seen = HashSet::with_capacity(tri2vtx.len() * 3);
    tri2vtx
        .iter()
        .all(|t| (0..3).all(|k| seen.insert((t[k], t[(k + 1) % 3]))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_a_flipped_triangle() {
        assert!(is_consistently_oriented(&[[0, 1, 2], [2, 1, 3]]));
        assert!(!is_consistently_oriented(&[[0, 1, 2], [1, 2, 3]]));
    }
}
