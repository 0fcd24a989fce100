//! Anti-aliasing of a [`Coverage`] where a mesh hides part of itself (a
//! grown nose's outline over the cheek): there neighbouring pixel centres
//! see surface points far apart in depth, and a render sampled at the
//! centres alone shows a pixel staircase. Those pixels are rasterized again at
//! sixteen points each and take their covered points' mean. The mesh's
//! own outline (against nothing) is left to the caller's seam (bgFusing).

use rayon::prelude::*;

use crate::Plane;
use crate::rasterize::{Barycentric, Coverage, UNCOVERED, interpolate_at};

/// Where in its pixel each subsample lies (from its corner): a 4×4 grid.
/// Over edges at every angle and offset it errs by 0.026 of the pixel's
/// area on average (0.125 at most); Direct3D's 8× pattern, at half the
/// cost, by 0.05 (0.23).
const PATTERN: [[f32; 2]; 16] = {
    let mut p = [[0.0; 2]; 16];
    let mut i = 0;
    while i < 16 {
        p[i] = [((i % 4) as f32 + 0.5) / 4.0, ((i / 4) as f32 + 0.5) / 4.0];
        i += 1;
    }
    p
};
const N: usize = PATTERN.len();

/// A pixel's subsamples: the nearest triangle each lies in (or
/// [`UNCOVERED`]) and where in it.
type Subsamples = [(u32, [f32; 3]); N];

/// The pixels of a coverage on an occlusion edge, with their subsamples.
#[derive(Debug, Clone, Default)]
pub struct EdgeSamples {
    /// Row-major pixel indices, ascending.
    pub pixel: Vec<usize>,
    /// `#pixel`: each pixel's subsamples.
    samples: Vec<Subsamples>,
}

/// How far apart in depth the surface points at neighbouring pixel centres
/// must be for the pixels to be on an occlusion edge (in `vtx2xyz`'s units,
/// the pixel's): on one surface less than a pixel, or a few where it turns
/// away from the view; where one part hides another (a nose over the
/// cheek), the depth between them.
const GAP: f32 = 3.0;

/// The pixels of `coverage` (of `tri2vtx: #F×3` at `vtx2xyz: #V×3`, as
/// rasterized) on an occlusion edge: covered, with a covered neighbour (of
/// eight) on a triangle that shares no vertex with the pixel's own and
/// more than [`GAP`] nearer or farther. The image's outermost pixels are
/// not resampled.
pub fn edge_samples(coverage: &Coverage, vtx2xyz: &[[f32; 3]], tri2vtx: &[[usize; 3]]) -> EdgeSamples {
    let (w, h) = (coverage.width, coverage.height);
    if w < 3 || h < 3 {
        return EdgeSamples::default();
    }
    let depth = |i: usize| {
        let (t, b) = (coverage.tri[i], coverage.bary[i]);
        let v = tri2vtx[t as usize];
        b[0] * vtx2xyz[v[0]][2] + b[1] * vtx2xyz[v[1]][2] + b[2] * vtx2xyz[v[2]][2]
    };
    // Apart on the mesh (no shared vertex; most neighbours share their
    // triangle) and in depth (a fine mesh's neighbours are on triangles a
    // few apart, but close; a steep surface's far apart in depth on one
    // triangle or the next).
    let occluding = |a: usize, b: usize| {
        let (ta, tb) = (coverage.tri[a], coverage.tri[b]);
        ta != tb
            && tb != UNCOVERED
            && {
                let (va, vb) = (tri2vtx[ta as usize], tri2vtx[tb as usize]);
                !va.iter().any(|v| vb.contains(v))
            }
            && (depth(a) - depth(b)).abs() > GAP
    };
    // The image's border rows and columns are left out: a window's border
    // is the background's.
    let pixel: Vec<usize> = (1..h.saturating_sub(1))
        .into_par_iter()
        .flat_map_iter(|y| {
            let occluding = &occluding;
            (1..w - 1).map(move |x| y * w + x).filter(move |&i| {
                coverage.tri[i] != UNCOVERED
                    && [i - w - 1, i - w, i - w + 1, i - 1, i + 1, i + w - 1, i + w, i + w + 1]
                        .into_iter()
                        .any(|n| occluding(i, n))
            })
        })
        .collect();
    // Every triangle over the edge pixels' subsamples, nearest first: a
    // second, sparse rasterization (a sliver along the outline may cover
    // subsamples and no pixel centre), in bands of rows as `rasterize`'s.
    const BAND: usize = 16;
    let nbands = h.div_ceil(BAND);
    let starts: Vec<usize> = (0..=nbands)
        .map(|b| pixel.partition_point(|&p| p < b * BAND * w))
        .collect();
    let mut slot = vec![u32::MAX; w * h];
    for (k, &p) in pixel.iter().enumerate() {
        slot[p] = k as u32;
    }
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); nbands];
    for (t, tri) in tri2vtx.iter().enumerate() {
        let p = tri.map(|v| vtx2xyz[v]);
        if let Some((_, (y0, y1))) = pixel_box(&p, w, h) {
            for b in y0 / BAND..=y1 / BAND {
                if starts[b] < starts[b + 1] {
                    bins[b].push(t as u32);
                }
            }
        }
    }
    let mut samples = vec![[(UNCOVERED, [0.0; 3]); N]; pixel.len()];
    let mut chunks = Vec::with_capacity(nbands);
    let mut rest = samples.as_mut_slice();
    for b in 0..nbands {
        let (chunk, tail) = rest.split_at_mut(starts[b + 1] - starts[b]);
        chunks.push(chunk);
        rest = tail;
    }
    chunks.into_par_iter().enumerate().for_each(|(b, chunk)| {
        let mut nearest = vec![[f32::INFINITY; N]; chunk.len()];
        let rows = b * BAND..((b + 1) * BAND).min(h);
        for &t in &bins[b] {
            let p = tri2vtx[t as usize].map(|v| vtx2xyz[v]);
            let (Some(bary_at), Some(((x0, x1), (y0, y1)))) = (Barycentric::new(&p), pixel_box(&p, w, h)) else {
                continue;
            };
            for y in y0.max(rows.start)..=y1.min(rows.end - 1) {
                for x in x0..=x1 {
                    let k = slot[y * w + x];
                    if k == u32::MAX || !bary_at.touches(x, y) {
                        continue;
                    }
                    let k = k as usize - starts[b];
                    for (s, [dx, dy]) in PATTERN.iter().enumerate() {
                        if let Some((bary, z)) = bary_at.at(x as f32 + dx, y as f32 + dy)
                            && z < nearest[k][s]
                        {
                            nearest[k][s] = z;
                            chunk[k][s] = (t, bary);
                        }
                    }
                }
            }
        }
    });
    EdgeSamples { pixel, samples }
}

/// The pixels (columns, rows; inclusive) whose squares the box of the
/// triangle of corners `p` overlaps, clipped to `w × h`; `None` outside or
/// for non-finite corners.
fn pixel_box(p: &[[f32; 3]; 3], w: usize, h: usize) -> Option<((usize, usize), (usize, usize))> {
    if p.iter().flatten().any(|c| !c.is_finite()) {
        return None;
    }
    let span = |k: usize, n: usize| {
        let lo = p[0][k].min(p[1][k]).min(p[2][k]).floor().max(0.0);
        let hi = p[0][k].max(p[1][k]).max(p[2][k]).floor().min(n as f32 - 1.0);
        (lo <= hi).then_some((lo as usize, hi as usize))
    };
    Some((span(0, w)?, span(1, h)?))
}

impl EdgeSamples {
    /// Replaces the edge pixels of `plane` (`f` of `vtx2attr: #V×D`
    /// interpolated at the pixel centres, [`Coverage::interpolate_map`]) by
    /// the mean of `f` over their covered subsamples; a pixel none of whose
    /// subsamples is covered (a sliver over its centre alone) keeps its
    /// centre's value.
    pub fn smooth<const D: usize, const K: usize>(
        &self,
        plane: &mut Plane<[f32; K]>,
        tri2vtx: &[[usize; 3]],
        vtx2attr: &[[f32; D]],
        f: impl Fn([f32; D]) -> [f32; K] + Sync,
    ) {
        let means: Vec<Option<[f32; K]>> = self
            .samples
            .par_iter()
            .map(|samples| {
                let mut sum = [0.0f32; K];
                let mut n = 0;
                for (t, b) in samples.iter().filter(|(t, _)| *t != UNCOVERED) {
                    for (s, v) in sum.iter_mut().zip(f(interpolate_at(tri2vtx, vtx2attr, *t, b))) {
                        *s += v;
                    }
                    n += 1;
                }
                (n > 0).then(|| sum.map(|s| s / n as f32))
            })
            .collect();
        for (&p, mean) in self.pixel.iter().zip(means) {
            if let Some(mean) = mean {
                plane.data[p] = mean;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rasterize::rasterize;

    /// A back square over the whole 32² image at depth 5, and before it a
    /// front triangle at depth 1 whose long edge runs at a shallow slope.
    fn scene() -> (Vec<[f32; 3]>, Vec<[usize; 3]>) {
        let v = vec![
            [0.0, 0.0, 5.0],
            [32.0, 0.0, 5.0],
            [32.0, 32.0, 5.0],
            [0.0, 32.0, 5.0],
            [-4.0, 30.0, 1.0],
            [36.0, 30.0, 1.0],
            [-4.0, 8.0, 1.0],
        ];
        (v, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    }

    /// The front triangle's share of pixel (x, y), by dense sampling.
    fn front_share(x: usize, y: usize) -> f32 {
        // Above the edge from (-4, 8) to (36, 30), the triangle is below it.
        let n = 64;
        let inside = (0..n * n)
            .filter(|s| {
                let px = x as f32 + ((s % n) as f32 + 0.5) / n as f32;
                let py = y as f32 + ((s / n) as f32 + 0.5) / n as f32;
                py <= 30.0 && py >= 8.0 + (px + 4.0) * 22.0 / 40.0
            })
            .count();
        inside as f32 / (n * n) as f32
    }

    #[test]
    fn pixels_on_an_occlusion_edge_take_the_share_each_surface_covers() {
        let (v, t) = scene();
        let cov = rasterize(32, 32, &v, &t);
        let edges = edge_samples(&cov, &v, &t);
        // Colour 1 on the front triangle, 0 behind it.
        let attr: Vec<[f32; 1]> = (0..v.len()).map(|i| [if i >= 4 { 1.0 } else { 0.0 }]).collect();
        let mut plane = cov.interpolate(&t, &attr);
        edges.smooth(&mut plane, &t, &attr, |a| a);
        let mut straddling = 0;
        // The image's outermost pixels are not resampled.
        for y in 1..31 {
            for x in 1..31 {
                let share = front_share(x, y);
                let got = plane.get(x, y)[0];
                // 16 subsamples: within a sixteenth and a bit of the area.
                assert!((got - share).abs() <= 0.09, "pixel ({x}, {y}): {got} for {share}");
                straddling += usize::from(share > 0.1 && share < 0.9);
            }
        }
        assert!(straddling > 20, "{straddling}");
        // Only pixels near the front triangle's edges were resampled: its
        // interior and the back square's far corner were not.
        assert!(!edges.pixel.contains(&(20 * 32 + 4)));
        assert!(!edges.pixel.contains(&(2 * 32 + 28)));
        assert!(edges.pixel.len() < 3 * 32 * 3);
    }

    #[test]
    fn a_continuous_surface_has_no_edge_pixels() {
        // A grid of 0.8-px cells over a 32² image: neighbouring pixels lie
        // on triangles that share no vertex.
        let n = 41;
        let grid = |depth: &dyn Fn(f32) -> f32| -> Vec<[f32; 3]> {
            (0..n * n)
                .map(|k| {
                    let (x, y) = ((k % n) as f32 * 0.8, (k / n) as f32 * 0.8);
                    [x, y, depth(x)]
                })
                .collect()
        };
        let t: Vec<[usize; 3]> = (0..(n - 1) * (n - 1))
            .flat_map(|k| {
                let a = (k / (n - 1)) * n + k % (n - 1);
                [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
            })
            .collect();
        // Flat, and turned away (2.5 px deeper per pixel to the right): no
        // edge; a 10-px step in depth across x = 16: an edge along it only.
        for (depth, edge) in [
            (&(|_: f32| 0.0f32) as &dyn Fn(f32) -> f32, false),
            (&|x: f32| 2.5 * x, false),
            (&|x: f32| if x < 16.0 { 0.0 } else { 10.0 }, true),
        ] {
            let v = grid(depth);
            let cov = rasterize(32, 32, &v, &t);
            let edges = edge_samples(&cov, &v, &t);
            assert_eq!(!edges.pixel.is_empty(), edge, "{:?}", edges.pixel.len());
            assert!(edges.pixel.iter().all(|&p| (p % 32).abs_diff(16) <= 2));
        }
        assert!(edge_samples(&rasterize(0, 32, &[], &[]), &[], &[]).pixel.is_empty());
    }
}
