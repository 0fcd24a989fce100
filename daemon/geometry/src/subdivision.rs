//! Interpolating 1-to-4 subdivision of a triangle mesh with crease edges.
//!
//! Each level splits every edge at a new vertex and every triangle into four.
//! Original vertices never move (the fitted landmarks stay where the model put
//! them). A new vertex on a crease edge (a boundary, or a feature curve such as
//! the lips) follows the four-point rule along the crease, so curves are
//! refined as curves and are not pulled across by the surface; one inside a
//! smooth region follows the butterfly stencil, or Loop's edge rule where the
//! butterfly's wings would reach across a crease or a hole. The stencils depend
//! on topology only, so the whole multi-level refinement is one sparse map
//! from base vertices, built once and applied to every fitted face.

use std::collections::{HashMap, HashSet};

use crate::{EdgeTopology, SparseRows, TopologyError};

/// A multi-level subdivision of a base mesh with `#V` vertices.
#[derive(Debug, Clone)]
pub struct Subdivision {
    /// Triangles of the refined mesh, `#F'×3`, oriented like the base.
    pub tri2vtx: Vec<[usize; 3]>,
    /// Refined positions from base positions (`#V'×#V`), the stencils above.
    pub smooth: SparseRows,
    /// Edge midpoints (`#V'×#V`), for attributes that must stay inside the
    /// convex hull of their neighbours, such as texture coordinates.
    pub linear: SparseRows,
    /// Per level, the new vertex on each edge of the previous level.
    levels: Vec<HashMap<(usize, usize), usize>>,
}

impl Subdivision {
    /// Refines `tri2vtx: #F×3` over `num_vtx` vertices `levels` times.
    /// `creases: #C×2` are vertex pairs that must be mesh edges (others are
    /// ignored); boundary edges are always creases.
    pub fn new(
        tri2vtx: &[[usize; 3]],
        num_vtx: usize,
        creases: &[[usize; 2]],
        levels: usize,
    ) -> Result<Self, TopologyError> {
        let mut tris = tri2vtx.to_vec();
        let mut n = num_vtx;
        let mut crease: HashSet<(usize, usize)> = creases.iter().map(|&[a, b]| sorted(a, b)).collect();
        let mut smooth = SparseRows::identity(n);
        let mut linear = SparseRows::identity(n);
        let mut maps = Vec::with_capacity(levels);
        for _ in 0..levels {
            let level = refine_once(&tris, n, &crease)?;
            smooth = level.smooth.compose(&smooth);
            linear = level.linear.compose(&linear);
            crease = level.crease;
            tris = level.tri2vtx;
            n = level.num_vtx;
            maps.push(level.edge2new);
        }
        Ok(Self {
            tri2vtx: tris,
            smooth,
            linear,
            levels: maps,
        })
    }

    pub fn num_vertices(&self) -> usize {
        self.smooth.num_rows()
    }

    /// The refined version of a base polyline (vertex indices): every
    /// consecutive pair that is a mesh edge gains its new vertices in order;
    /// a pair that is not an edge is kept as a jump. `closed` includes the
    /// pair (last, first).
    pub fn refine_polyline(&self, vtxs: &[usize], closed: bool) -> Vec<usize> {
        let mut cur = vtxs.to_vec();
        for map in &self.levels {
            let mut out = Vec::with_capacity(cur.len() * 2);
            let pairs = if closed { cur.len() } else { cur.len().saturating_sub(1) };
            for i in 0..pairs {
                let (a, b) = (cur[i], cur[(i + 1) % cur.len()]);
                out.push(a);
                if let Some(&m) = map.get(&sorted(a, b)) {
                    out.push(m);
                }
            }
            if !closed {
                out.extend(cur.last());
            }
            cur = out;
        }
        cur
    }

    /// The refined version of a base vertex set: its vertices plus, at each
    /// level, the new vertex of every edge with both ends in the set. Sorted.
    pub fn refine_set(&self, set: &[usize]) -> Vec<usize> {
        let mut cur: HashSet<usize> = set.iter().copied().collect();
        for map in &self.levels {
            let added: Vec<usize> = map
                .iter()
                .filter(|((a, b), _)| cur.contains(a) && cur.contains(b))
                .map(|(_, &m)| m)
                .collect();
            cur.extend(added);
        }
        let mut out: Vec<usize> = cur.into_iter().collect();
        out.sort_unstable();
        out
    }
}

struct Level {
    tri2vtx: Vec<[usize; 3]>,
    num_vtx: usize,
    smooth: SparseRows,
    linear: SparseRows,
    crease: HashSet<(usize, usize)>,
    edge2new: HashMap<(usize, usize), usize>,
}

fn refine_once(tri2vtx: &[[usize; 3]], n: usize, crease: &HashSet<(usize, usize)>) -> Result<Level, TopologyError> {
    let topo = EdgeTopology::new(tri2vtx, n)?;
    let is_crease = |e: usize| {
        let [a, b] = topo.edge2vtx[e];
        topo.is_boundary(e) || crease.contains(&(a, b))
    };
    // Crease neighbours of every vertex, for the four-point rule.
    let mut vtx2crease: Vec<Vec<usize>> = vec![Vec::new(); n];
    for e in 0..topo.num_edges() {
        if is_crease(e) {
            let [a, b] = topo.edge2vtx[e];
            vtx2crease[a].push(b);
            vtx2crease[b].push(a);
        }
    }
    let continuation = |v: usize, from: usize| -> Option<usize> {
        match vtx2crease[v].as_slice() {
            [x, y] if *x == from => Some(*y),
            [x, y] if *y == from => Some(*x),
            _ => None,
        }
    };
    let opposite = |t: usize, e: usize| -> usize {
        let k = topo.tri2edge[t]
            .iter()
            .position(|&x| x == e)
            .expect("tri2edge is consistent");
        tri2vtx[t][k]
    };
    // The vertex across edge (p, q) from the triangle `t` that holds it, if
    // the edge is not a crease.
    let wing = |t: usize, p: usize, q: usize| -> Option<usize> {
        let e = topo.edge(p, q)?;
        if is_crease(e) {
            return None;
        }
        let other = topo.edge2tri[e].iter().flatten().copied().find(|&s| s != t)?;
        Some(opposite(other, e))
    };

    let mut smooth_rows: Vec<Vec<(usize, f32)>> = (0..n).map(|v| vec![(v, 1.0)]).collect();
    let mut linear_rows: Vec<Vec<(usize, f32)>> = (0..n).map(|v| vec![(v, 1.0)]).collect();
    let mut edge2new = HashMap::with_capacity(topo.num_edges());
    let mut new_crease = HashSet::new();
    for e in 0..topo.num_edges() {
        let [a, b] = topo.edge2vtx[e];
        let m = n + e;
        edge2new.insert((a, b), m);
        linear_rows.push(vec![(a, 0.5), (b, 0.5)]);
        let row = if is_crease(e) {
            new_crease.insert(sorted(a, m));
            new_crease.insert(sorted(m, b));
            match (continuation(a, b), continuation(b, a)) {
                (Some(p), Some(q)) if p != q && p != b && q != a => {
                    vec![(p, -1.0 / 16.0), (a, 9.0 / 16.0), (b, 9.0 / 16.0), (q, -1.0 / 16.0)]
                }
                _ => vec![(a, 0.5), (b, 0.5)],
            }
        } else {
            let [Some(t0), Some(t1)] = topo.edge2tri[e] else {
                unreachable!("interior edge has two triangles")
            };
            let (c, d) = (opposite(t0, e), opposite(t1, e));
            let wings = [wing(t0, a, c), wing(t0, b, c), wing(t1, a, d), wing(t1, b, d)];
            if let [Some(w0), Some(w1), Some(w2), Some(w3)] = wings {
                let mut r = vec![(a, 0.5), (b, 0.5), (c, 0.125), (d, 0.125)];
                r.extend([w0, w1, w2, w3].map(|w| (w, -1.0 / 16.0)));
                r
            } else {
                vec![(a, 0.375), (b, 0.375), (c, 0.125), (d, 0.125)]
            }
        };
        smooth_rows.push(row);
    }
    let mid = |p: usize, q: usize| n + topo.edge(p, q).expect("triangle edges exist");
    let mut new_tris = Vec::with_capacity(tri2vtx.len() * 4);
    for &[v0, v1, v2] in tri2vtx {
        let (m01, m12, m20) = (mid(v0, v1), mid(v1, v2), mid(v2, v0));
        new_tris.extend([[v0, m01, m20], [m01, v1, m12], [m20, m12, v2], [m01, m12, m20]]);
    }
    Ok(Level {
        tri2vtx: new_tris,
        num_vtx: n + topo.num_edges(),
        smooth: SparseRows::from_rows(smooth_rows, n),
        linear: SparseRows::from_rows(linear_rows, n),
        crease: new_crease,
        edge2new,
    })
}

fn sorted(a: usize, b: usize) -> (usize, usize) {
    if a < b { (a, b) } else { (b, a) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{boundary_loops, euler_characteristic, is_consistently_oriented};

    /// An octahedron: closed, every vertex of valence 4.
    fn octahedron() -> (Vec<[f32; 3]>, Vec<[usize; 3]>) {
        let v = vec![
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let t = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        (v, t)
    }

    #[test]
    fn keeps_topology_invariants_and_base_vertices() {
        let (v, t) = octahedron();
        let sub = Subdivision::new(&t, 6, &[], 2).unwrap();
        assert_eq!(sub.tri2vtx.len(), 8 * 16);
        let topo = EdgeTopology::new(&sub.tri2vtx, sub.num_vertices()).unwrap();
        assert_eq!(euler_characteristic(sub.num_vertices(), &sub.tri2vtx, &topo), 2);
        assert!(is_consistently_oriented(&sub.tri2vtx));
        let refined = sub.smooth.apply(&v);
        assert_eq!(&refined[..6], &v[..]);
        // Rows of an affine-invariant stencil sum to one.
        for i in 0..sub.smooth.num_rows() {
            let s: f32 = sub.smooth.row(i).1.iter().sum();
            assert!((s - 1.0).abs() < 1e-5, "row {i} sums to {s}");
        }
    }

    #[test]
    fn a_crease_stays_a_polyline_of_its_own_vertices() {
        // A flat strip whose middle row is a crease; the refined crease must
        // stay on the line y = 0 whatever the surface around it does.
        let mut v = Vec::new();
        for y in [-1.0f32, 0.0, 1.0] {
            for x in 0..5 {
                v.push([x as f32, y, if y == 0.0 { 0.0 } else { 1.0 }]);
            }
        }
        let t = crate::grid_tri2vtx(5, 3);
        let crease: Vec<[usize; 2]> = (5..9).map(|i| [i, i + 1]).collect();
        let sub = Subdivision::new(&t, v.len(), &crease, 2).unwrap();
        let line = sub.refine_polyline(&[5, 6, 7, 8, 9], false);
        assert_eq!(line.len(), 17);
        let p = sub.smooth.apply(&v);
        for w in line.windows(2) {
            assert!(p[w[0]][0] < p[w[1]][0]);
        }
        for &i in &line {
            assert!(
                p[i][1].abs() < 1e-6 && p[i][2].abs() < 1e-6,
                "crease vertex {i} left the line: {:?}",
                p[i]
            );
        }
        let topo = EdgeTopology::new(&sub.tri2vtx, sub.num_vertices()).unwrap();
        assert_eq!(boundary_loops(&sub.tri2vtx, &topo).len(), 1);
        assert_eq!(sub.refine_set(&[5, 6]).len(), 5);
    }
}
