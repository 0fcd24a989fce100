//! Triangle rasterization with a depth buffer: which triangle is seen at each
//! pixel centre, and where in it. Rendering the caricature (I^t_c) and
//! resampling a photo through a deformed grid (3dWarping) are both an
//! interpolation of per-vertex attributes over this coverage.

use rayon::prelude::*;

use crate::Plane;

/// `tri` of an uncovered pixel.
pub const UNCOVERED: u32 = u32::MAX;

/// What [`rasterize`] saw, per pixel centre (`#width·height`, row-major).
#[derive(Debug, Clone)]
pub struct Coverage {
    pub width: usize,
    pub height: usize,
    /// The nearest triangle covering the pixel centre, or [`UNCOVERED`].
    pub tri: Vec<u32>,
    /// Barycentric coordinates of the pixel centre in that triangle.
    pub bary: Vec<[f32; 3]>,
}

/// Rasterizes `tri2vtx: #F×3` with `vtx2xyz: #V×3` in pixel coordinates (x
/// right, y down; z depth, the smaller nearer, 0 for a flat mesh) into
/// `width × height`. A pixel is covered when its centre lies inside or on a
/// triangle of either winding; where several cover it, the one with the
/// smallest interpolated z wins. Degenerate and non-finite triangles are
/// skipped.
pub fn rasterize(width: usize, height: usize, vtx2xyz: &[[f32; 3]], tri2vtx: &[[usize; 3]]) -> Coverage {
    // Bin triangles by the rows they touch, then fill bands of rows in
    // parallel: each band owns its slice of the buffers.
    const BAND: usize = 32;
    if width == 0 || height == 0 {
        return Coverage {
            width,
            height,
            tri: Vec::new(),
            bary: Vec::new(),
        };
    }
    let nbands = height.div_ceil(BAND);
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    for (t, tri) in tri2vtx.iter().enumerate() {
        let p = tri.map(|v| vtx2xyz[v]);
        if p.iter().flatten().any(|c| !c.is_finite()) {
            continue;
        }
        let (y0, y1) = (p[0][1].min(p[1][1]).min(p[2][1]), p[0][1].max(p[1][1]).max(p[2][1]));
        let Some((r0, r1)) = pixel_span(y0, y1, height) else {
            continue;
        };
        for bin in &mut bins[r0 / BAND..=r1 / BAND] {
            bin.push(t as u32);
        }
    }
    let mut tri = vec![UNCOVERED; width * height];
    let mut bary = vec![[0.0f32; 3]; width * height];
    let mut depth = vec![f32::INFINITY; width * height];
    tri.par_chunks_mut(BAND * width)
        .zip(bary.par_chunks_mut(BAND * width))
        .zip(depth.par_chunks_mut(BAND * width))
        .enumerate()
        .for_each(|(b, ((tri, bary), depth))| {
            let rows = (b * BAND, (b * BAND + BAND).min(height));
            for &t in &bins[b] {
                fill(
                    t,
                    tri2vtx[t as usize].map(|v| vtx2xyz[v]),
                    width,
                    rows,
                    tri,
                    bary,
                    depth,
                );
            }
        });
    Coverage {
        width,
        height,
        tri,
        bary,
    }
}

/// The pixel rows or columns whose centres lie in `[lo, hi]`, clipped to `0..n`.
fn pixel_span(lo: f32, hi: f32, n: usize) -> Option<(usize, usize)> {
    let first = (lo - 0.5).ceil().max(0.0);
    let last = (hi - 0.5).floor().min(n as f32 - 1.0);
    (first <= last).then_some((first as usize, last as usize))
}

/// Fills triangle `t` (corners `p`) into the rows `rows.0..rows.1`, whose
/// pixels start the band's slices.
fn fill(
    t: u32,
    p: [[f32; 3]; 3],
    width: usize,
    rows: (usize, usize),
    tri: &mut [u32],
    bary: &mut [[f32; 3]],
    depth: &mut [f32],
) {
    let Some(bary_at) = Barycentric::new(&p) else {
        return;
    };
    let (x0, x1) = (p[0][0].min(p[1][0]).min(p[2][0]), p[0][0].max(p[1][0]).max(p[2][0]));
    let (y0, y1) = (p[0][1].min(p[1][1]).min(p[2][1]), p[0][1].max(p[1][1]).max(p[2][1]));
    let (Some((c0, c1)), Some((r0, r1))) = (pixel_span(x0, x1, width), pixel_span(y0, y1, rows.1)) else {
        return;
    };
    for r in r0.max(rows.0)..=r1 {
        let y = r as f32 + 0.5;
        for c in c0..=c1 {
            let Some((w, z)) = bary_at.at(c as f32 + 0.5, y) else {
                continue;
            };
            let i = (r - rows.0) * width + c;
            if z < depth[i] {
                depth[i] = z;
                tri[i] = t;
                bary[i] = w;
            }
        }
    }
}

/// A triangle's barycentric coordinates as affine functions of the point,
/// about its first corner `o`: `w_k(x, y) = c[k] + gx[k]·(x − o.x) +
/// gy[k]·(y − o.y)`, and its corners' depths.
pub(crate) struct Barycentric {
    o: [f32; 2],
    c: [f32; 3],
    gx: [f32; 3],
    gy: [f32; 3],
    z: [f32; 3],
}

impl Barycentric {
    /// For the triangle of corners `p`; `None` for a degenerate one.
    pub(crate) fn new(p: &[[f32; 3]; 3]) -> Option<Self> {
        let o = [p[0][0], p[0][1]];
        let q = p.map(|c| [c[0] - o[0], c[1] - o[1]]);
        let area = q[1][0] * q[2][1] - q[2][0] * q[1][1];
        if area.abs() < 1e-12 || !area.is_finite() {
            return None;
        }
        let inv = 1.0 / area;
        // w_i is the doubled area of (point, corner j, corner k) over the
        // triangle's.
        let edge = |j: usize, k: usize| {
            (
                (q[j][0] * q[k][1] - q[k][0] * q[j][1]) * inv,
                (q[j][1] - q[k][1]) * inv,
                (q[k][0] - q[j][0]) * inv,
            )
        };
        let e = [edge(1, 2), edge(2, 0), edge(0, 1)];
        Some(Barycentric {
            o,
            c: e.map(|e| e.0),
            gx: e.map(|e| e.1),
            gy: e.map(|e| e.2),
            z: p.map(|c| c[2]),
        })
    }

    /// How far below 0 a coordinate may be for a point on the triangle: a
    /// small tolerance keeps shared edges watertight.
    const EPS: f32 = -1e-5;

    /// Whether the triangle reaches into pixel (x, y)'s square: no
    /// coordinate below [`Barycentric::EPS`] over the whole square.
    pub(crate) fn touches(&self, x: usize, y: usize) -> bool {
        let (cx, cy) = (x as f32 + 0.5 - self.o[0], y as f32 + 0.5 - self.o[1]);
        (0..3).all(|k| {
            self.c[k] + self.gx[k] * cx + self.gy[k] * cy + 0.5 * (self.gx[k].abs() + self.gy[k].abs()) >= Self::EPS
        })
    }

    /// The coordinates and depth at (x, y), if inside or on the triangle.
    #[inline]
    pub(crate) fn at(&self, x: f32, y: f32) -> Option<([f32; 3], f32)> {
        let (x, y) = (x - self.o[0], y - self.o[1]);
        let w0 = self.c[0] + self.gx[0] * x + self.gy[0] * y;
        let w1 = self.c[1] + self.gx[1] * x + self.gy[1] * y;
        let w2 = 1.0 - w0 - w1;
        (w0 >= Self::EPS && w1 >= Self::EPS && w2 >= Self::EPS)
            .then(|| ([w0, w1, w2], w0 * self.z[0] + w1 * self.z[1] + w2 * self.z[2]))
    }
}

/// `vtx2attr: #V×D` interpolated in triangle `t` at barycentric `b`.
#[inline]
pub(crate) fn interpolate_at<const D: usize>(
    tri2vtx: &[[usize; 3]],
    vtx2attr: &[[f32; D]],
    t: u32,
    b: &[f32; 3],
) -> [f32; D] {
    let mut out = [0.0f32; D];
    for (k, &v) in tri2vtx[t as usize].iter().enumerate() {
        for (o, a) in out.iter_mut().zip(&vtx2attr[v]) {
            *o += b[k] * a;
        }
    }
    out
}

impl Coverage {
    pub fn is_covered(&self, pixel: usize) -> bool {
        self.tri[pixel] != UNCOVERED
    }

    /// Covered pixels.
    pub fn mask(&self) -> Plane<bool> {
        Plane::from_vec(
            self.width,
            self.height,
            self.tri.iter().map(|&t| t != UNCOVERED).collect(),
        )
    }

    /// `vtx2attr: #V×D` interpolated at every covered pixel (0 elsewhere).
    pub fn interpolate<const D: usize>(&self, tri2vtx: &[[usize; 3]], vtx2attr: &[[f32; D]]) -> Plane<[f32; D]> {
        self.interpolate_map(tri2vtx, vtx2attr, |v| v, [0.0; D])
    }

    /// `f` of `vtx2attr: #V×D` interpolated at every covered pixel,
    /// `uncovered` elsewhere: one pass and one plane where
    /// [`Coverage::interpolate`] and a map would make two.
    pub fn interpolate_map<const D: usize, T: Copy + Send + Sync>(
        &self,
        tri2vtx: &[[usize; 3]],
        vtx2attr: &[[f32; D]],
        f: impl Fn([f32; D]) -> T + Sync,
        uncovered: T,
    ) -> Plane<T> {
        let data = self
            .tri
            .par_iter()
            .zip(&self.bary)
            .map(|(&t, b)| {
                if t == UNCOVERED {
                    return uncovered;
                }
                f(interpolate_at(tri2vtx, vtx2attr, t, b))
            })
            .collect();
        Plane::from_vec(self.width, self.height, data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_of_two_triangles_covers_exactly_its_pixel_centres_once() {
        // The square [2, 7]×[1, 5]: centres x 2.5..6.5, y 1.5..4.5.
        let v = [[2.0, 1.0, 0.0], [7.0, 1.0, 0.0], [7.0, 5.0, 0.0], [2.0, 5.0, 0.0]];
        let t = [[0, 1, 2], [0, 3, 2]]; // opposite windings
        let cov = rasterize(10, 8, &v, &t);
        for y in 0..8 {
            for x in 0..10 {
                let inside = (2..7).contains(&x) && (1..5).contains(&y);
                assert_eq!(cov.is_covered(y * 10 + x), inside, "pixel ({x}, {y})");
            }
        }
        // A linear attribute interpolates exactly.
        let attr: Vec<[f32; 2]> = v.iter().map(|p| [p[0], 3.0 * p[1] - p[0]]).collect();
        let at = cov.interpolate(&t, &attr);
        let p = at.get(4, 3);
        assert!(
            (p[0] - 4.5).abs() < 1e-5 && (p[1] - (3.0 * 3.5 - 4.5)).abs() < 1e-4,
            "{p:?}"
        );
    }

    #[test]
    fn the_nearest_triangle_wins_and_bad_triangles_are_skipped() {
        let v = [
            [0.0, 0.0, 5.0],
            [40.0, 0.0, 5.0],
            [0.0, 40.0, 5.0],
            [0.0, 0.0, 1.0],
            [40.0, 0.0, 1.0],
            [0.0, 40.0, 1.0],
            [f32::NAN, 0.0, 0.0],
        ];
        let t = [[0, 1, 2], [3, 4, 5], [6, 1, 2], [0, 0, 1]];
        let cov = rasterize(50, 50, &v, &t);
        assert_eq!(cov.tri[5 * 50 + 5], 1);
        assert!(rasterize(0, 50, &v, &t).tri.is_empty());
        assert!(!cov.is_covered(45 * 50 + 45));
        // Spans of many bands: every row of the triangle is filled.
        let covered_rows = (0..50).filter(|&y| cov.is_covered(y * 50)).count();
        assert_eq!(covered_rows, 40);
    }
}
