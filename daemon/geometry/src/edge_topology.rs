//! Unique undirected edges of a triangle mesh and their incident triangles.

use std::collections::HashMap;

/// The mesh is not an edge-manifold triangle mesh.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum TopologyError {
    #[error("triangle {tri} refers to vertex {vtx}, but the mesh has {num_vtx} vertices")]
    VertexOutOfRange { tri: usize, vtx: usize, num_vtx: usize },
    #[error("triangle {tri} is degenerate (repeats a vertex)")]
    DegenerateTriangle { tri: usize },
    #[error("edge ({0}, {1}) is shared by more than two triangles")]
    NonManifoldEdge(usize, usize),
}

/// Edges of a mesh with `tri2vtx: #F×3`.
///
/// * `edge2vtx: #E×2`, each with `edge2vtx[e][0] < edge2vtx[e][1]`, sorted;
/// * `edge2tri: #E×2`, the triangles on either side (`None` on a boundary);
/// * `tri2edge: #F×3`, where `tri2edge[t][k]` is the edge opposite corner `k`
///   (between corners `k+1` and `k+2`, libigl's convention).
#[derive(Debug, Clone)]
pub struct EdgeTopology {
    pub edge2vtx: Vec<[usize; 2]>,
    pub edge2tri: Vec<[Option<usize>; 2]>,
    pub tri2edge: Vec<[usize; 3]>,
    index: HashMap<(usize, usize), usize>,
}

impl EdgeTopology {
    /// Builds the edge tables; fails on out-of-range indices, degenerate
    /// triangles and edges with more than two incident triangles.
    pub fn new(tri2vtx: &[[usize; 3]], num_vtx: usize) -> Result<Self, TopologyError> {
        let mut pairs: Vec<(usize, usize)> = Vec::with_capacity(tri2vtx.len() * 3);
        for (t, tri) in tri2vtx.iter().enumerate() {
            for &v in tri {
                if v >= num_vtx {
                    return Err(TopologyError::VertexOutOfRange {
                        tri: t,
                        vtx: v,
                        num_vtx,
                    });
                }
            }
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0] {
                return Err(TopologyError::DegenerateTriangle { tri: t });
            }
            for k in 0..3 {
                pairs.push(sorted(tri[(k + 1) % 3], tri[(k + 2) % 3]));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let index: HashMap<(usize, usize), usize> = pairs.iter().enumerate().map(|(e, &p)| (p, e)).collect();
        let mut edge2tri = vec![[None, None]; pairs.len()];
        let mut tri2edge = vec![[0; 3]; tri2vtx.len()];
        for (t, tri) in tri2vtx.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = sorted(tri[(k + 1) % 3], tri[(k + 2) % 3]);
                let e = index[&(a, b)];
                tri2edge[t][k] = e;
                let slot = &mut edge2tri[e];
                if slot[0].is_none() {
                    slot[0] = Some(t);
                } else if slot[1].is_none() {
                    slot[1] = Some(t);
                } else {
                    return Err(TopologyError::NonManifoldEdge(a, b));
                }
            }
        }
        Ok(Self {
            edge2vtx: pairs.into_iter().map(|(a, b)| [a, b]).collect(),
            edge2tri,
            tri2edge,
            index,
        })
    }

    /// The edge between `a` and `b`, if there is one.
    pub fn edge(&self, a: usize, b: usize) -> Option<usize> {
        self.index.get(&sorted(a, b)).copied()
    }

    /// Whether edge `e` has a triangle on one side only.
    pub fn is_boundary(&self, e: usize) -> bool {
        self.edge2tri[e][1].is_none()
    }

    pub fn num_edges(&self) -> usize {
        self.edge2vtx.len()
    }
}

fn sorted(a: usize, b: usize) -> (usize, usize) {
    if a < b { (a, b) } else { (b, a) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_triangles_share_one_interior_edge() {
        let tri2vtx = [[0, 1, 2], [2, 1, 3]];
        let topo = EdgeTopology::new(&tri2vtx, 4).unwrap();
        assert_eq!(topo.num_edges(), 5);
        let e = topo.edge(2, 1).unwrap();
        assert_eq!(topo.edge2tri[e], [Some(0), Some(1)]);
        assert_eq!((0..5).filter(|&e| topo.is_boundary(e)).count(), 4);
        assert_eq!(topo.tri2edge[0][0], e);
    }

    #[test]
    fn rejects_non_manifold_and_bad_indices() {
        let fan = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        assert_eq!(
            EdgeTopology::new(&fan, 5).unwrap_err(),
            TopologyError::NonManifoldEdge(0, 1)
        );
        assert!(matches!(
            EdgeTopology::new(&[[0, 1, 7]], 3),
            Err(TopologyError::VertexOutOfRange { vtx: 7, .. })
        ));
        assert_eq!(
            EdgeTopology::new(&[[0, 1, 1]], 3).unwrap_err(),
            TopologyError::DegenerateTriangle { tri: 0 }
        );
    }
}
