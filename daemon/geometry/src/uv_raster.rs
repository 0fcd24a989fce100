//! Rasterizing per-vertex values into the UV domain, and sampling a UV map
//! back onto vertices: the "information flattening" of §4.2, as two sparse
//! linear maps fixed by topology and UVs alone, built once and applied to any
//! attribute.

use crate::SparseRows;

/// A `size×size` raster of a mesh's UV layout (`vtx2uv: #V×2`, u right, v
/// down, in [0, 1]; pixel (i, j) has its centre at ((i+½)/size, (j+½)/size)).
#[derive(Debug, Clone)]
pub struct UvRaster {
    pub size: usize,
    /// Pixels from vertices (`#size²×#V`, row-major pixels): barycentric
    /// interpolation inside triangles, copied outward by `dilate` pixels so
    /// bilinear sampling at boundary vertices never reads an empty pixel;
    /// empty rows elsewhere (holes, outside the layout).
    pub to_map: SparseRows,
    /// Vertices from pixels (`#V×#size²`): bilinear sampling at each
    /// vertex's UV, over the non-empty pixels only.
    pub from_map: SparseRows,
    /// Whether each pixel lies inside a triangle (before dilation), `#size²`.
    pub covered: Vec<bool>,
}

impl UvRaster {
    pub fn new(vtx2uv: &[[f32; 2]], tri2vtx: &[[usize; 3]], size: usize, dilate: usize) -> Self {
        let n = size * size;
        let mut rows: Vec<Vec<(usize, f32)>> = vec![Vec::new(); n];
        for t in tri2vtx {
            let [a, b, c] = t.map(|v| vtx2uv[v].map(|x| x * size as f32));
            let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            if area.abs() < 1e-12 {
                continue;
            }
            let lo = |k: usize| (a[k].min(b[k]).min(c[k]) - 0.5).floor().max(0.0) as usize;
            let hi = |k: usize| ((a[k].max(b[k]).max(c[k]) - 0.5).ceil().max(0.0) as usize).min(size - 1);
            for j in lo(1)..=hi(1) {
                for i in lo(0)..=hi(0) {
                    let p = [i as f32 + 0.5, j as f32 + 0.5];
                    let w = barycentric(p, a, b, c, area);
                    if w.iter().all(|&x| x >= -1e-6) && rows[j * size + i].is_empty() {
                        rows[j * size + i] = vec![(t[0], w[0]), (t[1], w[1]), (t[2], w[2])];
                    }
                }
            }
        }
        let covered: Vec<bool> = rows.iter().map(|r| !r.is_empty()).collect();
        for _ in 0..dilate {
            let prev = rows.clone();
            for j in 0..size {
                for i in 0..size {
                    if !prev[j * size + i].is_empty() {
                        continue;
                    }
                    let neighbours = [(i.wrapping_sub(1), j), (i + 1, j), (i, j.wrapping_sub(1)), (i, j + 1)];
                    if let Some(&(x, y)) = neighbours
                        .iter()
                        .find(|&&(x, y)| x < size && y < size && !prev[y * size + x].is_empty())
                    {
                        rows[j * size + i] = prev[y * size + x].clone();
                    }
                }
            }
        }
        let filled: Vec<bool> = rows.iter().map(|r| !r.is_empty()).collect();
        let from_rows = vtx2uv.iter().map(|uv| bilinear_taps(*uv, size, &filled));
        let from_map = SparseRows::from_rows(from_rows.collect::<Vec<_>>(), n);
        Self {
            size,
            to_map: SparseRows::from_rows(rows, vtx2uv.len()),
            from_map,
            covered,
        }
    }

    /// Rasterizes `vtx2val: #V×D` into a `size×size×D` map (row-major).
    pub fn flatten<const D: usize>(&self, vtx2val: &[[f32; D]]) -> Vec<[f32; D]> {
        self.to_map.apply(vtx2val)
    }

    /// Samples a `size×size×D` map back at every vertex.
    pub fn sample<const D: usize>(&self, map: &[[f32; D]]) -> Vec<[f32; D]> {
        self.from_map.apply(map)
    }
}

fn barycentric(p: [f32; 2], a: [f32; 2], b: [f32; 2], c: [f32; 2], area: f32) -> [f32; 3] {
    let cross = |u: [f32; 2], v: [f32; 2], w: [f32; 2]| (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0]);
    [cross(p, b, c) / area, cross(a, p, c) / area, cross(a, b, p) / area]
}

/// Bilinear weights of the (up to four) filled pixels around `uv`,
/// renormalized; empty if none is filled.
fn bilinear_taps(uv: [f32; 2], size: usize, filled: &[bool]) -> Vec<(usize, f32)> {
    let (x, y) = (uv[0] * size as f32 - 0.5, uv[1] * size as f32 - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let mut taps = Vec::with_capacity(4);
    for (dx, dy, w) in [
        (0, 0, (1.0 - fx) * (1.0 - fy)),
        (1, 0, fx * (1.0 - fy)),
        (0, 1, (1.0 - fx) * fy),
        (1, 1, fx * fy),
    ] {
        let (xi, yi) = (x0 as i64 + dx, y0 as i64 + dy);
        if xi < 0 || yi < 0 || xi >= size as i64 || yi >= size as i64 || w <= 0.0 {
            continue;
        }
        let k = yi as usize * size + xi as usize;
        if filled[k] {
            taps.push((k, w));
        }
    }
    let total: f32 = taps.iter().map(|t| t.1).sum();
    taps.iter_mut().for_each(|t| t.1 /= total);
    taps
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square [0.05, 0.95]² split into an n×n grid of triangle pairs.
    fn grid(n: usize) -> (Vec<[f32; 2]>, Vec<[usize; 3]>) {
        let mut uv = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                uv.push([0.05 + 0.9 * i as f32 / n as f32, 0.05 + 0.9 * j as f32 / n as f32]);
            }
        }
        (uv, crate::grid_tri2vtx(n + 1, n + 1))
    }

    #[test]
    fn linear_functions_survive_the_round_trip() {
        let (uv, tris) = grid(20);
        let r = UvRaster::new(&uv, &tris, 64, 2);
        let f: Vec<[f32; 1]> = uv.iter().map(|p| [3.0 * p[0] - 2.0 * p[1] + 1.0]).collect();
        let map = r.flatten(&f);
        // Inside the layout the map is the linear function itself.
        for j in 0..64 {
            for i in 0..64 {
                if r.covered[j * 64 + i] {
                    let (u, v) = ((i as f32 + 0.5) / 64.0, (j as f32 + 0.5) / 64.0);
                    assert!((map[j * 64 + i][0] - (3.0 * u - 2.0 * v + 1.0)).abs() < 1e-4);
                }
            }
        }
        let back = r.sample(&map);
        let worst = f
            .iter()
            .zip(&back)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f32::max);
        // Interior vertices are exact; boundary ones read dilated (constant) pixels.
        assert!(worst < 0.05, "round-trip error {worst}");
        let outside = (0..64 * 64).filter(|&k| !r.covered[k]).count();
        assert!(
            outside > 0 && r.to_map.row(0).0.is_empty(),
            "corners outside the layout stay empty"
        );
    }

    #[test]
    fn a_smooth_bump_round_trips_within_a_percent() {
        let (uv, tris) = grid(40);
        let r = UvRaster::new(&uv, &tris, 64, 2);
        let f: Vec<[f32; 1]> = uv
            .iter()
            .map(|p| [1.0 + 0.5 * (-((p[0] - 0.5).powi(2) + (p[1] - 0.4).powi(2)) / 0.02).exp()])
            .collect();
        let back = r.sample(&r.flatten(&f));
        let worst = f
            .iter()
            .zip(&back)
            .map(|(a, b)| (a[0] - b[0]).abs() / a[0])
            .fold(0.0, f32::max);
        assert!(worst < 0.01, "relative round-trip error {worst}");
    }
}
