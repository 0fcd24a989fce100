//! Render (§5, first paragraph): the caricature mesh M_c textured from the
//! photo through M's correspondence with it, re-rendered into the photo's
//! frame: I^t_c, the input of detailEnhance. The same coverage gives the
//! per-pixel normals of M and M_c that reShading compares.

use caric_geometry::per_vertex_normals;
use caric_imaging::rasterize::{Coverage, rasterize};
use caric_imaging::{Border, Plane, sample_bilinear};
use glam::Vec2;

/// A textured render.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// `width × height`, 0–255; black where `mask` is false.
    pub color: Plane<[f32; 3]>,
    /// Pixels the mesh covers.
    pub mask: Plane<bool>,
    /// Which triangle each pixel sees, and where in it.
    pub coverage: Coverage,
}

/// Renders `tri2vtx: #F×3` at `vtx2xyz: #V×3` (output pixels; z, the
/// smaller nearer) into `width × height`, textured bilinearly from `texture`
/// at `vtx2uv: #V×2` (texture pixels). For the caricature, `vtx2xyz` is M_c
/// and `vtx2uv` is M's own x, y: the photo is the texture.
pub fn render(
    texture: &Plane<[f32; 3]>,
    vtx2uv: &[[f32; 2]],
    vtx2xyz: &[[f32; 3]],
    tri2vtx: &[[usize; 3]],
    width: usize,
    height: usize,
) -> Rendered {
    let coverage = rasterize(width, height, vtx2xyz, tri2vtx);
    let color = coverage.interpolate_map(
        tri2vtx,
        vtx2uv,
        |p| sample_bilinear(texture, Vec2::from(p), Border::Replicate),
        [0.0; 3],
    );
    Rendered {
        color,
        mask: coverage.mask(),
        coverage,
    }
}

impl Rendered {
    /// Unit normals, per pixel, of the mesh `vtx2xyz: #V×3` over the same
    /// triangles (M_c's own, or M's at the same surface points), interpolated
    /// from its vertex normals; zero where uncovered.
    pub fn normals(&self, vtx2xyz: &[[f32; 3]], tri2vtx: &[[usize; 3]]) -> Plane<[f32; 3]> {
        self.interpolate_normals(&per_vertex_normals(vtx2xyz, tri2vtx), tri2vtx)
    }

    /// [`Rendered::normals`] from the vertex normals `vtx2normal: #V×3`
    /// (for a mesh whose normals are known already).
    pub fn interpolate_normals(&self, vtx2normal: &[[f32; 3]], tri2vtx: &[[usize; 3]]) -> Plane<[f32; 3]> {
        let unit = |v: [f32; 3]| {
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if len > 0.0 { v.map(|c| c / len) } else { [0.0; 3] }
        };
        self.coverage.interpolate_map(tri2vtx, vtx2normal, unit, [0.0; 3])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use caric_geometry::grid_tri2vtx;

    /// A flat grid mesh over `[8, 56]²` of a 64² image, vertices every 8 px,
    /// wound as the face mesh is (counter-clockwise on screen).
    fn grid() -> (Vec<[f32; 3]>, Vec<[usize; 3]>) {
        let v = (0..7)
            .flat_map(|j| (0..7).map(move |i| [8.0 + 8.0 * i as f32, 8.0 + 8.0 * j as f32, 0.0]))
            .collect();
        (v, grid_tri2vtx(7, 7).into_iter().map(|[a, b, c]| [a, c, b]).collect())
    }

    fn texture() -> Plane<[f32; 3]> {
        let data = (0..64 * 64)
            .map(|i| [(i % 64) as f32 * 3.0, (i / 64) as f32 * 2.0, 100.0])
            .collect();
        Plane::from_vec(64, 64, data)
    }

    #[test]
    fn the_identity_mesh_reproduces_the_texture_where_it_covers() {
        let (v, t) = grid();
        let uv: Vec<[f32; 2]> = v.iter().map(|p| [p[0], p[1]]).collect();
        let tex = texture();
        let r = render(&tex, &uv, &v, &t, 64, 64);
        let mut covered = 0;
        for y in 0..64 {
            for x in 0..64 {
                let inside = (8..56).contains(&x) && (8..56).contains(&y);
                assert_eq!(*r.mask.get(x, y), inside, "({x}, {y})");
                if inside {
                    covered += 1;
                    let (a, b) = (r.color.get(x, y), tex.get(x, y));
                    assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-3), "({x}, {y}): {a:?} vs {b:?}");
                } else {
                    assert_eq!(*r.color.get(x, y), [0.0; 3]);
                }
            }
        }
        assert_eq!(covered, 48 * 48);
    }

    #[test]
    fn a_stretched_mesh_magnifies_the_texture_and_normals_follow_the_geometry() {
        let (v, t) = grid();
        let uv: Vec<[f32; 2]> = v.iter().map(|p| [p[0], p[1]]).collect();
        // Twice as wide about x = 32: the texture's x ramp is halved in slope.
        let wide: Vec<[f32; 3]> = v.iter().map(|p| [32.0 + 2.0 * (p[0] - 32.0), p[1], 0.0]).collect();
        let r = render(&texture(), &uv, &wide, &t, 128, 64);
        let (a, b) = (r.color.get(40, 30)[0], r.color.get(50, 30)[0]);
        assert!(((b - a) - 15.0).abs() < 1e-2, "{a} {b}");
        // A plane receding with x faces the camera and +x.
        let tilted: Vec<[f32; 3]> = v.iter().map(|p| [p[0], p[1], p[0]]).collect();
        let n = r.normals(&tilted, &t);
        let p = n.get(40, 30);
        let s = 0.5f32.sqrt();
        assert!(
            (p[0] - s).abs() < 1e-4 && p[1].abs() < 1e-4 && (p[2] + s).abs() < 1e-4,
            "{p:?}"
        );
        assert_eq!(*n.get(1, 1), [0.0; 3]);
    }
}
