//! Ordered boundary loops of a triangle mesh.

use crate::EdgeTopology;

/// The boundary loops of `tri2vtx: #F×3`, each an ordered list of vertex
/// indices following the triangles' orientation (a loop's first vertex is its
/// smallest index; loops sorted by first vertex). Assumes an edge-manifold,
/// consistently oriented mesh whose boundary vertices each lie on one loop.
pub fn boundary_loops(tri2vtx: &[[usize; 3]], topo: &EdgeTopology) -> Vec<Vec<usize>> {
    use std::collections::HashMap;
    // Directed boundary edges as the adjacent triangle traverses them.
    let mut next: HashMap<usize, usize> = HashMap::new();
    for (e, tris) in topo.edge2tri.iter().enumerate() {
        if tris[1].is_some() {
            continue;
        }
        let Some(t) = tris[0] else { continue };
        let k = topo.tri2edge[t]
            .iter()
            .position(|&x| x == e)
            .expect("tri2edge is consistent");
        next.insert(tri2vtx[t][(k + 1) % 3], tri2vtx[t][(k + 2) % 3]);
    }
    let mut starts: Vec<usize> = next.keys().copied().collect();
    starts.sort_unstable();
    let mut visited = std::collections::HashSet::new();
    let mut loops = Vec::new();
    for s in starts {
        if visited.contains(&s) {
            continue;
        }
        let mut lp = vec![s];
        visited.insert(s);
        let mut v = next[&s];
        while v != s && visited.insert(v) {
            lp.push(v);
            match next.get(&v) {
                Some(&w) => v = w,
                None => break,
            }
        }
        loops.push(lp);
    }
    loops
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_with_two_triangles_has_one_loop_of_four() {
        let tri2vtx = [[0, 1, 2], [0, 2, 3]];
        let topo = EdgeTopology::new(&tri2vtx, 4).unwrap();
        assert_eq!(boundary_loops(&tri2vtx, &topo), vec![vec![0, 1, 2, 3]]);
    }

    #[test]
    fn annulus_has_two_loops() {
        // Outer square 0..4, inner square 4..8, eight triangles between them.
        let mut tri2vtx = Vec::new();
        for i in 0..4 {
            let (o0, o1, i0, i1) = (i, (i + 1) % 4, 4 + i, 4 + (i + 1) % 4);
            tri2vtx.push([o0, o1, i1]);
            tri2vtx.push([o0, i1, i0]);
        }
        let topo = EdgeTopology::new(&tri2vtx, 8).unwrap();
        let loops = boundary_loops(&tri2vtx, &topo);
        assert_eq!(loops.len(), 2);
        assert_eq!(loops[0], vec![0, 1, 2, 3]);
        assert_eq!(loops[1], vec![4, 7, 6, 5]);
    }
}
