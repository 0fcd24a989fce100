//! Render (§5, first paragraph): the caricature mesh M_c textured from the
//! photo through M's correspondence with it, re-rendered into the photo's
//! frame: I^t_c, the input of detailEnhance. Where the photo does not show
//! M's own surface (hidden behind M itself: a nose's underside on a face
//! seen from above), its pixel is the occluder's, so that surface takes a
//! harmonic fill of the seen surface's colours instead ([`unseen_fill`]),
//! which shows once an edit uncovers it. The same coverage gives the
//! per-pixel normals of M and M_c that reShading compares. Where M_c hides
//! part of itself (a grown nose's outline over the cheek) both are
//! anti-aliased ([`caric_imaging::edge_samples`]).

use caric_geometry::{Harmonic, SolveError, harmonic, per_vertex_normals};
use caric_imaging::rasterize::{Coverage, rasterize};
use caric_imaging::{Border, EdgeSamples, Plane, edge_samples, sample_bicubic, sample_bilinear};
use glam::Vec2;

/// A textured render.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// `width × height`, 0–255; black where `mask` is false.
    pub color: Plane<[f32; 3]>,
    /// Pixels the mesh covers.
    pub mask: Plane<bool>,
    /// Which triangle each pixel centre sees, and where in it.
    pub coverage: Coverage,
    /// The pixels where the mesh hides part of itself, sampled finer:
    /// `color` and the normals are their subsamples' mean there.
    pub edges: EdgeSamples,
}

/// Renders `tri2vtx: #F×3` at `vtx2xyz: #V×3` (output pixels; z, the
/// smaller nearer) into `width × height`, textured bicubically from `texture`
/// at `vtx2uv: #V×2` (texture pixels). For the caricature, `vtx2xyz` is M_c
/// and `vtx2uv` is M's own x, y: the photo is the texture. Where the texture
/// does not show every vertex, `fill: #V×4` gives each one's `[r, g, b,
/// seen]` ([`unseen_fill`]), and each pixel takes `seen · texture + (1 −
/// seen) · rgb`, both interpolated over its triangle.
pub fn render(
    texture: &Plane<[f32; 3]>,
    vtx2uv: &[[f32; 2]],
    fill: Option<&[[f32; 4]]>,
    vtx2xyz: &[[f32; 3]],
    tri2vtx: &[[usize; 3]],
    width: usize,
    height: usize,
) -> Rendered {
    let coverage = rasterize(width, height, vtx2xyz, tri2vtx);
    let edges = edge_samples(&coverage, vtx2xyz, tri2vtx);
    let sample = |uv: [f32; 2]| sample_bicubic(texture, Vec2::from(uv));
    let color = match fill {
        None => {
            let mut color = coverage.interpolate_map(tri2vtx, vtx2uv, sample, [0.0; 3]);
            edges.smooth(&mut color, tri2vtx, vtx2uv, sample);
            color
        }
        Some(fill) => {
            let vtx2attr: Vec<[f32; 6]> = vtx2uv
                .iter()
                .zip(fill)
                .map(|(uv, f)| [uv[0], uv[1], f[0], f[1], f[2], f[3]])
                .collect();
            let blend = |a: [f32; 6]| {
                let seen = a[5];
                let own = if seen > 0.0 { sample([a[0], a[1]]) } else { [0.0; 3] };
                [0, 1, 2].map(|k| seen * own[k] + (1.0 - seen) * a[2 + k])
            };
            let mut color = coverage.interpolate_map(tri2vtx, &vtx2attr, blend, [0.0; 3]);
            edges.smooth(&mut color, tri2vtx, &vtx2attr, blend);
            color
        }
    };
    Rendered {
        color,
        mask: coverage.mask(),
        coverage,
        edges,
    }
}

/// `#V×4`: per vertex of the mesh `vtx2xyz: #V×3` (`tri2vtx: #F×3`) as the
/// photo `texture` shows it at `vtx2uv: #V×2`, `[r, g, b, 1]` where `seen`
/// (its own pixel), and `[r, g, b, 0]` harmonically filled from the seen
/// vertices where not (a nose's underside, hidden behind its tip on a face
/// seen from above: its pixel shows the tip). An unseen vertex no seen one
/// reaches keeps its pixel.
pub fn unseen_fill(
    texture: &Plane<[f32; 3]>,
    vtx2uv: &[[f32; 2]],
    vtx2xyz: &[[f32; 3]],
    tri2vtx: &[[usize; 3]],
    seen: &[bool],
) -> Result<Vec<[f32; 4]>, SolveError> {
    let own = |v: usize| sample_bilinear(texture, Vec2::from(vtx2uv[v]), Border::Replicate);
    let mut fill: Vec<[f32; 4]> = (0..vtx2xyz.len())
        .map(|v| {
            let [r, g, b] = own(v);
            [r, g, b, 1.0]
        })
        .collect();
    // The triangles that touch an unseen vertex, on their own vertices.
    let near: Vec<[usize; 3]> = tri2vtx
        .iter()
        .filter(|t| t.iter().any(|&v| !seen[v]))
        .copied()
        .collect();
    if near.is_empty() {
        return Ok(fill);
    }
    let mut local = vec![usize::MAX; vtx2xyz.len()];
    let mut global = Vec::new();
    for &v in near.iter().flatten() {
        if local[v] == usize::MAX {
            local[v] = global.len();
            global.push(v);
        }
    }
    // Unseen vertices of components with no seen vertex stay as they are.
    let mut reached = vec![false; global.len()];
    for (i, &v) in global.iter().enumerate() {
        reached[i] = seen[v];
    }
    loop {
        let mut grew = false;
        for t in &near {
            if t.iter().any(|&v| reached[local[v]]) {
                for &v in t {
                    grew |= !std::mem::replace(&mut reached[local[v]], true);
                }
            }
        }
        if !grew {
            break;
        }
    }
    let known: Vec<usize> = (0..global.len()).filter(|&i| seen[global[i]] || !reached[i]).collect();
    if known.len() == global.len() {
        return Ok(fill);
    }
    let xyz: Vec<[f64; 3]> = global.iter().map(|&v| vtx2xyz[v].map(f64::from)).collect();
    let tris: Vec<[usize; 3]> = near.iter().map(|t| t.map(|v| local[v])).collect();
    let values: Vec<[f64; 3]> = known
        .iter()
        .map(|&i| std::array::from_fn(|k| f64::from(fill[global[i]][k])))
        .collect();
    let filled = harmonic(&xyz, &tris, &known, &values, Harmonic::K1)?;
    for (i, &v) in global.iter().enumerate() {
        if !seen[v] && reached[i] {
            // The cotangent weights of obtuse triangles can overshoot.
            let [r, g, b] = filled[i].map(|c| (c as f32).clamp(0.0, 255.0));
            fill[v] = [r, g, b, 0.0];
        }
    }
    Ok(fill)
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
        let mut normals = self.coverage.interpolate_map(tri2vtx, vtx2normal, unit, [0.0; 3]);
        self.edges.smooth(&mut normals, tri2vtx, vtx2normal, unit);
        for &p in &self.edges.pixel {
            normals.data[p] = unit(normals.data[p]);
        }
        normals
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
        let r = render(&tex, &uv, None, &v, &t, 64, 64);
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

    /// A vertex the photo does not show (its pixel is its occluder's, here
    /// a bright spot on the texture's ramp) takes the harmonic fill of the
    /// seen ones, which on a flat grid is the ramp itself; the render there
    /// shows the fill, not the spot.
    #[test]
    fn an_unseen_vertex_is_filled_from_the_seen_ones_not_its_pixel() {
        let (v, t) = grid();
        let uv: Vec<[f32; 2]> = v.iter().map(|p| [p[0], p[1]]).collect();
        let mut tex = texture();
        // Vertex 24, the middle of the 7×7 grid, at (32, 32).
        let hidden = 24;
        for y in 29..36 {
            for x in 29..36 {
                tex.data[y * 64 + x] = [255.0; 3];
            }
        }
        let seen: Vec<bool> = (0..v.len()).map(|i| i != hidden).collect();
        let fill = unseen_fill(&tex, &uv, &v, &t, &seen).unwrap();
        assert_eq!(fill[hidden][3], 0.0);
        // The texture's value at x: pixel x − ½ (pixel centres at i + ½).
        let ramp = |x: f32, y: f32| [(x - 0.5) * 3.0, (y - 0.5) * 2.0, 100.0];
        let want = ramp(32.0, 32.0);
        assert!(
            (0..3).all(|k| (fill[hidden][k] - want[k]).abs() < 1e-3),
            "{:?}",
            fill[hidden]
        );
        assert!(fill.iter().enumerate().all(|(i, f)| i == hidden || f[3] == 1.0));
        let r = render(&tex, &uv, Some(&fill), &v, &t, 64, 64);
        // The pixel centre half a pixel from the vertex: the seen corners'
        // share of it (1/16) still reads the spot; the rest is the fill.
        let (at, want) = (r.color.get(32, 32), ramp(32.5, 32.5));
        let share = 1.0 / 16.0;
        assert!(
            (0..3).all(|k| (at[k] - ((1.0 - share) * want[k] + share * 255.0)).abs() < 1.0),
            "{at:?}"
        );
        // Away from it, the texture itself.
        assert_eq!(r.color.get(12, 12), tex.get(12, 12));
    }

    #[test]
    fn a_stretched_mesh_magnifies_the_texture_and_normals_follow_the_geometry() {
        let (v, t) = grid();
        let uv: Vec<[f32; 2]> = v.iter().map(|p| [p[0], p[1]]).collect();
        // Twice as wide about x = 32: the texture's x ramp is halved in slope.
        let wide: Vec<[f32; 3]> = v.iter().map(|p| [32.0 + 2.0 * (p[0] - 32.0), p[1], 0.0]).collect();
        let r = render(&texture(), &uv, None, &wide, &t, 128, 64);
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
