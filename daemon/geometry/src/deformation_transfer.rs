//! Deformation transfer (Sumner & Popović 2004) between meshes of one
//! topology, in the gradient domain of a fixed rest mesh.
//!
//! A source pair (rest X, deformed Y) gives each triangle its deformation
//! gradient `S_t = [Y-edges, n_Y]·[X-edges, n_X]⁻¹` (3×3; Sumner's fourth
//! vertex along the normal, scaled by `1/√|e₁×e₂|`, so that the gradient
//! also says how the triangle turns out of its plane). A target rest Z
//! deformed alike has, on every triangle, the edges `S_t·(Z_b − Z_a)`; the
//! mesh whose cotangent Laplacian coordinates those edges give is the
//! transferred deformation. The Laplacian is X's, fixed, so the system is
//! factorized once and each transfer is a back-substitution — an
//! approximation of Sumner's least squares (which measures on Z) that is
//! exact where Z = X: the transfer then gives Y back.

use crate::cotmatrix::{corner_cotangents, cross, sub};

/// The rest mesh's per-triangle data.
pub struct DeformationTransfer {
    tri2vtx: Vec<[usize; 3]>,
    /// `#F`: the inverse of `[e₁ e₂ n]` (columns) of the rest triangle, or
    /// `None` where it is degenerate (its gradient is then the identity).
    rest_inv: Vec<Option<[[f64; 3]; 3]>>,
    /// `#F×3`: ½cot of each corner's angle in the rest mesh, the triangle's
    /// share of `cotmatrix`'s weight on the opposite edge.
    half_cot: Vec<[f64; 3]>,
}

/// `#F` deformation gradients, row-major 3×3.
pub type Gradients = Vec<[[f64; 3]; 3]>;

impl DeformationTransfer {
    /// For the rest mesh `vtx2xyz: #V×3`, `tri2vtx: #F×3` (indices `< #V`).
    pub fn new(vtx2xyz: &[[f64; 3]], tri2vtx: &[[usize; 3]]) -> Self {
        let corners = |t: &[usize; 3]| t.map(|v| vtx2xyz[v]);
        Self {
            rest_inv: tri2vtx.iter().map(|t| inverse(frame(corners(t)))).collect(),
            half_cot: tri2vtx
                .iter()
                .map(|t| corner_cotangents(corners(t)).map(|c| 0.5 * c))
                .collect(),
            tri2vtx: tri2vtx.to_vec(),
        }
    }

    /// The gradients of the rest mesh → `deformed: #V×3`. A triangle
    /// degenerate in either mesh gets the identity.
    pub fn gradients(&self, deformed: &[[f64; 3]]) -> Gradients {
        self.tri2vtx
            .iter()
            .zip(&self.rest_inv)
            .map(|(t, inv)| match inv {
                Some(inv) => {
                    let f = frame(t.map(|v| deformed[v]));
                    if f.iter().flatten().all(|c| c.is_finite()) {
                        mul(f, *inv)
                    } else {
                        IDENTITY
                    }
                }
                None => IDENTITY,
            })
            .collect()
    }

    /// `#V`: each vertex's mean of its triangles' `gradients` (the identity
    /// for a vertex on none), for a mesh of `num_vertices`.
    pub fn vertex_gradients(&self, gradients: &[[[f64; 3]; 3]], num_vertices: usize) -> Gradients {
        let mut sum = vec![[[0.0; 3]; 3]; num_vertices];
        let mut count = vec![0usize; num_vertices];
        for (t, g) in self.tri2vtx.iter().zip(gradients) {
            for &v in t {
                count[v] += 1;
                for r in 0..3 {
                    for c in 0..3 {
                        sum[v][r][c] += g[r][c];
                    }
                }
            }
        }
        sum.iter()
            .zip(&count)
            .map(|(s, &n)| match n {
                0 => IDENTITY,
                n => s.map(|row| row.map(|x| x / n as f64)),
            })
            .collect()
    }

    /// `#V×3`: the Laplacian coordinates (`L·x`, L the rest mesh's
    /// cotangent Laplacian, libigl's sign) of `target: #V×3` deformed by
    /// `gradients` triangle by triangle.
    pub fn laplacian_coordinates(&self, gradients: &[[[f64; 3]; 3]], target: &[[f64; 3]]) -> Vec<[f64; 3]> {
        let mut delta = vec![[0.0; 3]; target.len()];
        for ((t, s), w) in self.tri2vtx.iter().zip(gradients).zip(&self.half_cot) {
            for k in 0..3 {
                // Corner k is opposite the edge from corner k+1 to k+2.
                let (a, b) = (t[(k + 1) % 3], t[(k + 2) % 3]);
                let e = apply(*s, sub(target[b], target[a]));
                for d in 0..3 {
                    delta[a][d] += w[k] * e[d];
                    delta[b][d] -= w[k] * e[d];
                }
            }
        }
        delta
    }
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `[e₁ e₂ n]` as columns, row-major: the edges from corner 0 and the
/// normal scaled by `1/√|e₁×e₂|` (Sumner's fourth vertex).
fn frame(p: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let (e1, e2) = (sub(p[1], p[0]), sub(p[2], p[0]));
    let c = cross(e1, e2);
    let s = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().sqrt();
    let n = c.map(|x| x / s);
    std::array::from_fn(|r| [e1[r], e2[r], n[r]])
}

fn inverse(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let cof = |r: usize, c: usize| {
        let (r1, r2, c1, c2) = ((r + 1) % 3, (r + 2) % 3, (c + 1) % 3, (c + 2) % 3);
        m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]
    };
    let det = m[0][0] * cof(0, 0) + m[0][1] * cof(0, 1) + m[0][2] * cof(0, 2);
    let scale = m.iter().flatten().map(|c| c * c).sum::<f64>();
    // Relative threshold (det scales as the cube of the lengths); rejects NaN.
    if det.abs().partial_cmp(&(1e-12 * scale.powf(1.5))) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    Some(std::array::from_fn(|r| std::array::from_fn(|c| cof(c, r) / det)))
}

fn mul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|k| a[r][k] * b[k][c]).sum()))
}

fn apply(m: [[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{cotmatrix, laplacian_coordinates};

    /// A bumpy 5×5 grid of vertices, 32 triangles.
    fn patch() -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
        let mut x = Vec::new();
        for j in 0..5 {
            for i in 0..5 {
                let (u, v) = (i as f64, j as f64);
                x.push([u, v, 0.3 * (u * 0.9).sin() * (v * 1.3).cos()]);
            }
        }
        let mut t = Vec::new();
        for j in 0..4 {
            for i in 0..4 {
                let a = j * 5 + i;
                t.push([a, a + 1, a + 6]);
                t.push([a, a + 6, a + 5]);
            }
        }
        (x, t)
    }

    fn close(a: &[[f64; 3]], b: &[[f64; 3]], tol: f64) -> bool {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(p, q)| (p - q).abs() <= tol)
    }

    #[test]
    fn the_deformed_rest_gives_the_deformed_mesh_s_laplacian_coordinates() {
        let (x, t) = patch();
        let y: Vec<[f64; 3]> = x
            .iter()
            .map(|p| [p[0] + 0.2 * p[1], 1.1 * p[1], p[2] + 0.1 * p[0] * p[0]])
            .collect();
        let dt = DeformationTransfer::new(&x, &t);
        let l = cotmatrix(&x, &t);
        let got = dt.laplacian_coordinates(&dt.gradients(&y), &x);
        assert!(close(&got, &laplacian_coordinates(&l, &y), 1e-9));
    }

    #[test]
    fn each_gradient_carries_its_triangle_s_edges() {
        let (x, t) = patch();
        let a = [[1.2, 0.3, 0.0], [-0.1, 0.9, 0.2], [0.05, 0.0, 1.1]];
        let y: Vec<[f64; 3]> = x.iter().map(|&p| apply(a, p)).collect();
        let dt = DeformationTransfer::new(&x, &t);
        let s = dt.gradients(&y);
        // The edges map exactly (the normal need not: an affine map does
        // not keep normals, Sumner's fourth vertex does).
        for (tri, g) in t.iter().zip(&s) {
            for (i, j) in [(0, 1), (1, 2), (2, 0)] {
                let e = apply(*g, sub(x[tri[j]], x[tri[i]]));
                let want = sub(y[tri[j]], y[tri[i]]);
                assert!(e.iter().zip(want).all(|(p, q)| (p - q).abs() < 1e-12));
            }
        }
    }

    #[test]
    fn a_rotation_of_the_source_rotates_the_target_s_coordinates() {
        let (x, t) = patch();
        let (c, s) = (0.6f64.cos(), 0.6f64.sin());
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let y: Vec<[f64; 3]> = x.iter().map(|&p| apply(r, p)).collect();
        // Another rest shape of the same topology (taller bumps).
        let z: Vec<[f64; 3]> = x.iter().map(|p| [p[0], p[1], 2.0 * p[2]]).collect();
        let dt = DeformationTransfer::new(&x, &t);
        let got = dt.laplacian_coordinates(&dt.gradients(&y), &z);
        // Every gradient is the rotation itself (a rigid map keeps the
        // normal), so each edge of Z is rotated: the coordinates are those
        // of Z rotated, with X's weights.
        let zr: Vec<[f64; 3]> = z.iter().map(|&p| apply(r, p)).collect();
        let want = dt.laplacian_coordinates(&vec![IDENTITY; t.len()], &zr);
        assert!(close(&got, &want, 1e-9));
    }

    #[test]
    fn a_vertex_s_gradient_is_its_triangles_mean() {
        let (x, t) = patch();
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let y: Vec<[f64; 3]> = x.iter().map(|&p| apply(r, p)).collect();
        let dt = DeformationTransfer::new(&x, &t);
        let per_vertex = dt.vertex_gradients(&dt.gradients(&y), x.len() + 1);
        // A rigid turn: every triangle's gradient is the turn, so is every
        // vertex's; a vertex on no triangle gets the identity.
        for g in &per_vertex[..x.len()] {
            assert!(
                g.iter()
                    .flatten()
                    .zip(r.iter().flatten())
                    .all(|(a, b)| (a - b).abs() < 1e-12)
            );
        }
        assert_eq!(per_vertex[x.len()], IDENTITY);
    }

    #[test]
    fn degenerate_triangles_take_the_identity() {
        let x = vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let dt = DeformationTransfer::new(&x, &[[0, 1, 2]]);
        let y = vec![[0.0; 3], [0.0, 1.0, 0.0], [f64::NAN, 0.0, 0.0]];
        assert_eq!(dt.gradients(&y), vec![IDENTITY]);
    }
}
