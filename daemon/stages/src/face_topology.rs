//! The MediaPipe face mesh's topology (`models/topology/facemesh.json`, made
//! by `models/topology/build_topology.py`) and its subdivision, built once per
//! process: triangles, UVs, mirror pairs, the midline and the named feature
//! curves, on the 468-vertex base mesh and on the refined mesh.

use std::collections::BTreeMap;

use caric_geometry::{EdgeTopology, Subdivision, TopologyError, boundary_loops};
use serde::Deserialize;

/// Number of vertices of the base mesh (the landmark model's output).
pub const NUM_BASE_VERTICES: usize = 468;

/// Subdivision levels: 468 → 1,790 → 6,990 vertices.
pub const SUBDIVISION_LEVELS: usize = 2;

/// The named feature curves of §4.1. Left and right are the subject's own, as
/// in MediaPipe: the subject's left eye is on the image's right.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum CurveName {
    Silhouette,
    RightEye,
    LeftEye,
    RightEyebrow,
    LeftEyebrow,
    Nose,
    LipsOuter,
    LipsInner,
}

impl CurveName {
    pub const ALL: [CurveName; 8] = [
        CurveName::Silhouette,
        CurveName::RightEye,
        CurveName::LeftEye,
        CurveName::RightEyebrow,
        CurveName::LeftEyebrow,
        CurveName::Nose,
        CurveName::LipsOuter,
        CurveName::LipsInner,
    ];

    /// The key used in files and on the wire.
    pub fn key(self) -> &'static str {
        match self {
            CurveName::Silhouette => "silhouette",
            CurveName::RightEye => "right_eye",
            CurveName::LeftEye => "left_eye",
            CurveName::RightEyebrow => "right_eyebrow",
            CurveName::LeftEyebrow => "left_eyebrow",
            CurveName::Nose => "nose",
            CurveName::LipsOuter => "lips_outer",
            CurveName::LipsInner => "lips_inner",
        }
    }
}

/// A curve as vertex indices into a mesh.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VertexCurve {
    pub closed: bool,
    pub vertices: Vec<usize>,
}

/// One resolution of the face mesh: the base or the subdivided one.
#[derive(Debug, Clone)]
pub struct MeshLevel {
    /// `#F×3`, counter-clockwise in UV with v down, i.e. as the face is seen
    /// in a photo (y down).
    pub tri2vtx: Vec<[usize; 3]>,
    /// `#V×2`, the parametric domain (u right, v down, both in [0, 1]).
    pub vtx2uv: Vec<[f32; 2]>,
    /// The feature curves, in [`CurveName::ALL`] order.
    pub curves: Vec<(CurveName, VertexCurve)>,
    /// Vertices on the face's symmetry line, forehead to chin, as chains of
    /// mesh edges (split at the mouth opening).
    pub midline: Vec<Vec<usize>>,
    /// MediaPipe's named vertex sets (`FACEMESH_LIPS`, ...), sorted.
    pub sets: BTreeMap<String, Vec<usize>>,
}

impl MeshLevel {
    pub fn num_vertices(&self) -> usize {
        self.vtx2uv.len()
    }

    pub fn curve(&self, name: CurveName) -> &VertexCurve {
        &self
            .curves
            .iter()
            .find(|(n, _)| *n == name)
            .expect("every curve is present")
            .1
    }
}

/// The face mesh at both resolutions and the map between them.
#[derive(Debug, Clone)]
pub struct FaceTopology {
    pub base: MeshLevel,
    pub refined: MeshLevel,
    /// Refined positions from base positions.
    pub subdivision: Subdivision,
    /// For each base vertex, its left/right mirror image (self on the midline).
    pub mirror: Vec<usize>,
    /// The anchor ring around the refined mesh.
    pub skirt: Skirt,
}

/// A ring of vertices just outside the silhouette, joined to it by a strip of
/// triangles. The mesh has no back of the head, where the paper puts its
/// position constraints; the ring is anchored instead, reaching
/// into hair, ears and neck, so the silhouette itself stays free to move.
/// Ring vertex `k` has index `refined.num_vertices() + k`.
#[derive(Debug, Clone)]
pub struct Skirt {
    /// For each ring vertex, the silhouette vertex it extends outward (`#R`).
    pub ring2vtx: Vec<usize>,
    /// The strip's triangles (`#2R×3`), oriented like the refined mesh.
    pub tri2vtx: Vec<[usize; 3]>,
}

impl Skirt {
    /// Around the refined mesh's silhouette, which must be its outer
    /// boundary loop.
    fn new(refined: &MeshLevel) -> Result<Self, FaceTopologyError> {
        let edges = EdgeTopology::new(&refined.tri2vtx, refined.num_vertices())?;
        let silhouette = &refined.curve(CurveName::Silhouette).vertices;
        // The boundary loop runs the way the triangles see their boundary
        // edges; the strip's triangles must see the shared edge the other way.
        let outer = boundary_loops(&refined.tri2vtx, &edges)
            .into_iter()
            .find(|l| l.len() == silhouette.len() && l.contains(&silhouette[0]))
            .ok_or_else(|| FaceTopologyError::Invalid("the silhouette is not the outer boundary loop".into()))?;
        let n = refined.num_vertices();
        let r = outer.len();
        let mut tri2vtx = Vec::with_capacity(2 * r);
        for k in 0..r {
            let (s0, s1) = (outer[k], outer[(k + 1) % r]);
            let (r0, r1) = (n + k, n + (k + 1) % r);
            // The mesh has s0 → s1; the strip goes s1 → s0.
            tri2vtx.push([s1, s0, r0]);
            tri2vtx.push([s1, r0, r1]);
        }
        Ok(Self {
            ring2vtx: outer,
            tri2vtx,
        })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FaceTopologyError {
    #[error("models/topology/facemesh.json: {0}")]
    Parse(#[from] serde_json::Error),
    #[error("models/topology/facemesh.json: {0}")]
    Invalid(String),
    #[error("models/topology/facemesh.json: {0}")]
    Topology(#[from] TopologyError),
}

#[derive(Deserialize)]
struct RawTopology {
    format: String,
    num_vertices: usize,
    triangles: Vec<[usize; 3]>,
    uv: Vec<[f32; 2]>,
    mirror: Vec<usize>,
    midline: RawMidline,
    curves: BTreeMap<String, RawCurve>,
    sets: BTreeMap<String, Vec<usize>>,
}

#[derive(Deserialize)]
struct RawMidline {
    chains: Vec<Vec<usize>>,
}

#[derive(Deserialize)]
struct RawCurve {
    closed: bool,
    vertices: Vec<usize>,
}

impl FaceTopology {
    /// Vertices of the skirted mesh: the refined mesh's, then the ring's.
    pub fn num_skirted_vertices(&self) -> usize {
        self.refined.num_vertices() + self.skirt.ring2vtx.len()
    }

    /// UVs of the skirted mesh (`#(V'+R)×2`): the refined mesh's, then each
    /// ring vertex's silhouette UV pushed 10 % further from the layout's
    /// centre, so the ring lies just outside [0, 1]-ish face domain.
    pub fn skirted_vtx2uv(&self) -> Vec<[f32; 2]> {
        let uv = &self.refined.vtx2uv;
        let ring = &self.skirt.ring2vtx;
        let c = ring
            .iter()
            .fold([0.0f32; 2], |a, &v| [a[0] + uv[v][0], a[1] + uv[v][1]])
            .map(|x| x / ring.len() as f32);
        uv.iter()
            .copied()
            .chain(
                ring.iter()
                    .map(|&v| [c[0] + 1.1 * (uv[v][0] - c[0]), c[1] + 1.1 * (uv[v][1] - c[1])]),
            )
            .collect()
    }

    /// Triangles of the skirted mesh (`#F'+2R × 3`).
    pub fn skirted_tri2vtx(&self) -> Vec<[usize; 3]> {
        self.refined
            .tri2vtx
            .iter()
            .chain(&self.skirt.tri2vtx)
            .copied()
            .collect()
    }

    /// The topology bundled with this build.
    pub fn bundled() -> Result<Self, FaceTopologyError> {
        Self::from_json(include_str!("../../../models/topology/facemesh.json"))
    }

    pub fn from_json(text: &str) -> Result<Self, FaceTopologyError> {
        let raw: RawTopology = serde_json::from_str(text)?;
        let invalid = |m: String| FaceTopologyError::Invalid(m);
        if raw.format != "caricshop.facemesh-topology/1" {
            return Err(invalid(format!("unknown format {:?}", raw.format)));
        }
        let n = raw.num_vertices;
        if n != NUM_BASE_VERTICES || raw.uv.len() != n || raw.mirror.len() != n {
            return Err(invalid(format!(
                "expected {NUM_BASE_VERTICES} vertices, UVs and mirrors"
            )));
        }
        let in_range = |v: &usize| *v < n;
        let mut curves = Vec::new();
        for name in CurveName::ALL {
            let c = raw
                .curves
                .get(name.key())
                .ok_or_else(|| invalid(format!("missing curve {}", name.key())))?;
            if c.vertices.len() < 2 || !c.vertices.iter().all(in_range) {
                return Err(invalid(format!("curve {} has bad vertices", name.key())));
            }
            curves.push((
                name,
                VertexCurve {
                    closed: c.closed,
                    vertices: c.vertices.clone(),
                },
            ));
        }
        if !raw.mirror.iter().all(in_range)
            || !raw.midline.chains.iter().flatten().all(in_range)
            || !raw.sets.values().flatten().all(in_range)
        {
            return Err(invalid("an index is out of range".into()));
        }
        // Feature curves are creases: refined as curves, not smoothed across.
        let creases: Vec<[usize; 2]> = curves
            .iter()
            .flat_map(|(_, c)| {
                let k = c.vertices.len();
                let pairs = if c.closed { k } else { k - 1 };
                (0..pairs).map(move |i| [c.vertices[i], c.vertices[(i + 1) % k]])
            })
            .collect();
        let subdivision = Subdivision::new(&raw.triangles, n, &creases, SUBDIVISION_LEVELS)?;
        let base = MeshLevel {
            tri2vtx: raw.triangles,
            vtx2uv: raw.uv,
            curves,
            midline: raw.midline.chains,
            sets: raw.sets,
        };
        let refined = MeshLevel {
            tri2vtx: subdivision.tri2vtx.clone(),
            vtx2uv: subdivision.linear.apply(&base.vtx2uv),
            curves: base
                .curves
                .iter()
                .map(|(name, c)| {
                    (
                        *name,
                        VertexCurve {
                            closed: c.closed,
                            vertices: subdivision.refine_polyline(&c.vertices, c.closed),
                        },
                    )
                })
                .collect(),
            midline: base
                .midline
                .iter()
                .map(|c| subdivision.refine_polyline(c, false))
                .collect(),
            sets: base
                .sets
                .iter()
                .map(|(k, s)| (k.clone(), subdivision.refine_set(s)))
                .collect(),
        };
        let skirt = Skirt::new(&refined)?;
        Ok(Self {
            base,
            refined,
            subdivision,
            mirror: raw.mirror,
            skirt,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use caric_geometry::{EdgeTopology, boundary_loops, euler_characteristic, is_consistently_oriented};

    #[test]
    fn base_and_refined_meshes_are_oriented_manifolds_with_four_holes() {
        let topo = FaceTopology::bundled().unwrap();
        for level in [&topo.base, &topo.refined] {
            let n = level.num_vertices();
            let edges = EdgeTopology::new(&level.tri2vtx, n).expect("edge-manifold");
            assert_eq!(
                euler_characteristic(n, &level.tri2vtx, &edges),
                -2,
                "disc with three holes"
            );
            assert!(is_consistently_oriented(&level.tri2vtx));
            let mut sizes: Vec<usize> = boundary_loops(&level.tri2vtx, &edges).iter().map(Vec::len).collect();
            sizes.sort_unstable();
            let k = if n == NUM_BASE_VERTICES { 1 } else { 4 };
            assert_eq!(
                sizes,
                vec![16 * k, 16 * k, 20 * k, 36 * k],
                "eyes, inner lips, outer ring"
            );
            // Every vertex is used by a triangle.
            let mut used = vec![false; n];
            level.tri2vtx.iter().flatten().for_each(|&v| used[v] = true);
            assert!(used.iter().all(|&u| u));
        }
        assert_eq!(topo.base.tri2vtx.len(), 852);
        assert_eq!(topo.refined.num_vertices(), 6990, "a few thousand vertices");
    }

    #[test]
    fn the_skirt_is_an_oriented_strip_around_the_silhouette() {
        let topo = FaceTopology::bundled().unwrap();
        let n = topo.num_skirted_vertices();
        let tris = topo.skirted_tri2vtx();
        assert_eq!(n, 6990 + 144);
        let edges = EdgeTopology::new(&tris, n).expect("edge-manifold");
        assert_eq!(
            euler_characteristic(n, &tris, &edges),
            -2,
            "an annulus added changes nothing"
        );
        assert!(is_consistently_oriented(&tris));
        let loops = boundary_loops(&tris, &edges);
        let outer = loops
            .iter()
            .find(|l| l.len() == 144 && l[0] >= 6990)
            .expect("the ring is the new outer boundary");
        assert!(outer.iter().all(|&v| v >= 6990));
        let mut sil = topo.skirt.ring2vtx.clone();
        sil.sort_unstable();
        let mut want = topo.refined.curve(CurveName::Silhouette).vertices.clone();
        want.sort_unstable();
        assert_eq!(sil, want);
    }

    #[test]
    fn refined_mesh_keeps_every_semantic_set_and_uvs_in_the_unit_square() {
        let topo = FaceTopology::bundled().unwrap();
        let refined_edges = EdgeTopology::new(&topo.refined.tri2vtx, topo.refined.num_vertices()).unwrap();
        for ((name, base), (_, fine)) in topo.base.curves.iter().zip(&topo.refined.curves) {
            // The base vertices, in order, then one new vertex per base edge per level.
            let k = base.vertices.len();
            let segments = if base.closed { k } else { k - 1 };
            assert_eq!(
                fine.vertices.len(),
                segments * 4 + usize::from(!base.closed),
                "{}",
                name.key()
            );
            assert_eq!(
                fine.vertices.iter().step_by(4).copied().collect::<Vec<_>>(),
                base.vertices,
                "{}",
                name.key()
            );
            let pairs = if fine.closed {
                fine.vertices.len()
            } else {
                fine.vertices.len() - 1
            };
            for i in 0..pairs {
                let (a, b) = (fine.vertices[i], fine.vertices[(i + 1) % fine.vertices.len()]);
                assert!(
                    refined_edges.edge(a, b).is_some(),
                    "{}: {a}-{b} is not an edge",
                    name.key()
                );
            }
        }
        for (set, base) in &topo.base.sets {
            let fine = &topo.refined.sets[set];
            assert!(
                base.iter().all(|v| fine.binary_search(v).is_ok()),
                "{set} lost a vertex"
            );
            assert!(fine.len() > base.len(), "{set} gained its edge vertices");
        }
        assert!(topo.refined.vtx2uv.iter().flatten().all(|&t| (0.0..=1.0).contains(&t)));
        // Mirror is an involution.
        assert!((0..NUM_BASE_VERTICES).all(|v| topo.mirror[topo.mirror[v]] == v));
    }
}
