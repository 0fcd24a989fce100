//! Poisson blending of a large mask at a working resolution: the membrane
//! d = f − src (Farbman et al. 2009) is smooth away from the mask's edge, so
//! it is solved on cells of k×k pixels there and at full resolution only on
//! a band along the edge, where the boundary's detail lives (a harmonic
//! function's detail dies away from its boundary over the scale of that
//! detail). Agarwala (2007) does the same with a quadtree; here the two grids
//! alternate (Schwarz) until the band settles.

use std::collections::VecDeque;

use rayon::prelude::*;

use crate::poisson::{TOLERANCE, poisson_blend};
use crate::{Plane, Rect};

/// [`poisson_blend`] with the membrane solved on cells of `k×k` pixels deep
/// inside `mask` (interpolated bilinearly between their centres) and at full
/// resolution within about 4k px of its edge. Each round solves the band,
/// held to the exact boundary values outside the mask and to the cells'
/// membrane inside, then the cells, held to the band's values where the two
/// overlap (the band's inner 3k px); each round shrinks the difference
/// from the full solve about fourfold, and they stop once the band changes
/// by less than 2 × [`TOLERANCE`]. `k ≤ 1` is
/// [`poisson_blend`] itself.
///
/// Planes as for [`poisson_blend`] (W×H; sizes must agree).
pub fn poisson_blend_coarse<const C: usize>(
    dst: &Plane<[f32; C]>,
    src: &Plane<[f32; C]>,
    mask: &Plane<bool>,
    k: usize,
) -> Plane<[f32; C]> {
    if k <= 1 {
        return poisson_blend(dst, src, mask);
    }
    let (w, h) = dst.size();
    assert!(
        src.size() == (w, h) && mask.size() == (w, h),
        "poisson_blend_coarse: planes of different sizes"
    );
    let mut out = dst.clone();
    let Some(Rect { x0, y0, x1, y1 }) = Rect::bounding(mask) else {
        return out;
    };
    // The region: the mask's box and a ring of one cell, inside the image.
    let (rx0, ry0) = (x0.saturating_sub(k), y0.saturating_sub(k));
    let region = Region {
        k,
        w: (x1 + k).min(w) - rx0,
        h: (y1 + k).min(h) - ry0,
    };
    let pixel = |l: usize| (ry0 + l / region.w) * w + rx0 + l % region.w;
    let n = region.w * region.h;
    let m: Vec<bool> = (ry0..ry0 + region.h)
        .flat_map(|y| &mask.data[y * w + rx0..][..region.w])
        .copied()
        .collect();
    // d is known outside the mask next to it (the boundary values) and,
    // once solved, in the mask.
    let mut d: Vec<Option<[f32; C]>> = (0..n)
        .map(|l| {
            let p = pixel(l);
            (!m[l] && region.neighbours(l).into_iter().flatten().any(|q| m[q]))
                .then(|| std::array::from_fn(|c| dst.data[p][c] - src.data[p][c]))
        })
        .collect();
    let (band, deep) = ((4 * k + 2) as u32, (k + 1) as u32);
    // Past `reach` steps every pixel's cells are all deeper than `deep`
    // (they lie within 3k + 2 steps of it).
    let reach = band + 2 * k as u32 + 2;
    let steps = region.steps_inside(&m, &d, reach);

    // Cells: unknown in the first round where all their pixels are in the
    // mask (held to the boundary values), later where all are deeper than
    // the band's middle (held to the band's values).
    let (cw, ch) = (region.w.div_ceil(k), region.h.div_ceil(k));
    let (mut first, mut later) = (vec![true; cw * ch], vec![true; cw * ch]);
    for y in 0..region.h {
        for x in 0..region.w {
            let (l, c) = (y * region.w + x, y / k * cw + x / k);
            first[c] &= m[l];
            later[c] &= m[l] && steps[l] > deep;
        }
    }
    let first = Cells::new(cw, ch, first, &region);
    let later = Cells::new(cw, ch, later, &region);

    // At full resolution: the band, and any pixel the cells do not surround.
    let unknown: Vec<usize> = (0..n)
        .filter(|&l| m[l] && (steps[l] <= band || (steps[l] <= reach && !later.surround(&region, l))))
        .collect();
    let system = Band::new(&unknown, &m, &region);
    let (mut cells, mut coarse) = (&first, first.solve(&d));
    // The band starts from the first cells' membrane where they reach.
    for &l in &unknown {
        d[l] = first.interpolate(&region, &coarse, l);
    }
    for _ in 0..MAX_ROUNDS {
        for &l in &system.held {
            d[l] = Some(
                cells
                    .interpolate(&region, &coarse, l)
                    .expect("the cells surround a pixel off the band"),
            );
        }
        let mut change = 0.0f32;
        for (&l, v) in unknown.iter().zip(system.solve(&d)) {
            change = match d[l] {
                Some(old) => (0..C).map(|c| (v[c] - old[c]).abs()).fold(change, f32::max),
                None => f32::INFINITY,
            };
            d[l] = Some(v);
        }
        // Each round's change is about a quarter of the last (measured), so
        // what is left of the error is about a third of this change.
        if change.is_nan() || change < 2.0 * TOLERANCE {
            break;
        }
        (cells, coarse) = (&later, later.solve(&d));
    }
    let rows = out.data.par_chunks_mut(w).skip(ry0).take(region.h).enumerate();
    rows.for_each(|(y, row)| {
        for x in 0..region.w {
            let l = y * region.w + x;
            if m[l] {
                let v = d[l]
                    .or_else(|| cells.interpolate(&region, &coarse, l))
                    .expect("the cells surround a pixel deep in the mask");
                let p = (ry0 + y) * w + rx0 + x;
                row[rx0 + x] = std::array::from_fn(|c| src.data[p][c] + v[c]);
            }
        }
    });
    out
}

/// A bound on the rounds, which shrink the error about fourfold each.
const MAX_ROUNDS: usize = 12;

/// A bound on the band's conjugate-gradient iterations, which a band of a
/// few dozen pixels meets long before.
const BAND_ITERATIONS: usize = 400;

/// The pixels solved over, `w×h` row-major, grouped in cells of `k×k`.
struct Region {
    k: usize,
    w: usize,
    h: usize,
}

impl Region {
    /// The 4-neighbours of pixel `l` (−x, +x, −y, +y), None past the edge.
    fn neighbours(&self, l: usize) -> [Option<usize>; 4] {
        let (x, y) = (l % self.w, l / self.w);
        [
            (x > 0).then(|| l - 1),
            (x + 1 < self.w).then(|| l + 1),
            (y > 0).then(|| l - self.w),
            (y + 1 < self.h).then(|| l + self.w),
        ]
    }

    /// Steps (4-connected) from the pixels where `boundary` is known into
    /// `mask`, up to `limit`; 0 outside the mask, `u32::MAX` farther.
    fn steps_inside<T>(&self, mask: &[bool], boundary: &[Option<T>], limit: u32) -> Vec<u32> {
        let mut steps: Vec<u32> = mask.iter().map(|&m| if m { u32::MAX } else { 0 }).collect();
        let mut queue: VecDeque<usize> = (0..mask.len()).filter(|&l| boundary[l].is_some()).collect();
        while let Some(l) = queue.pop_front() {
            if steps[l] >= limit {
                continue;
            }
            for q in self.neighbours(l).into_iter().flatten() {
                if steps[q] == u32::MAX {
                    steps[q] = steps[l] + 1;
                    queue.push_back(q);
                }
            }
        }
        steps
    }
}

/// The coarse grid: `cw×ch` cells, the unknown ones solved for, each of the
/// others that borders one held to the mean of the known values on its pixels.
struct Cells {
    cw: usize,
    ch: usize,
    unknown: Vec<bool>,
    /// Per cell bordering an unknown one: its index and pixels.
    holders: Vec<(usize, Vec<usize>)>,
}

impl Cells {
    fn new(cw: usize, ch: usize, unknown: Vec<bool>, region: &Region) -> Self {
        let k = region.k;
        let holders = (0..cw * ch)
            .filter(|&c| {
                let (x, y) = (c % cw, c / cw);
                !unknown[c]
                    && [
                        (x > 0).then(|| c - 1),
                        (x + 1 < cw).then(|| c + 1),
                        (y > 0).then(|| c - cw),
                        (y + 1 < ch).then(|| c + cw),
                    ]
                    .into_iter()
                    .flatten()
                    .any(|q| unknown[q])
            })
            .map(|c| {
                let (x, y) = (c % cw * k, c / cw * k);
                let pixels = (y..(y + k).min(region.h))
                    .flat_map(|py| (x..(x + k).min(region.w)).map(move |px| py * region.w + px))
                    .collect();
                (c, pixels)
            })
            .collect();
        Self {
            cw,
            ch,
            unknown,
            holders,
        }
    }

    /// The cells' membrane, held to the mean of `d` over each holder's pixels.
    fn solve<const C: usize>(&self, d: &[Option<[f32; C]>]) -> Plane<[f32; C]> {
        let mut fixed = Plane::filled(self.cw, self.ch, [0.0; C]);
        for (c, pixels) in &self.holders {
            let (mut sum, mut count) = ([0.0f32; C], 0usize);
            for v in pixels.iter().filter_map(|&l| d[l]) {
                (0..C).for_each(|q| sum[q] += v[q]);
                count += 1;
            }
            if count > 0 {
                fixed.data[*c] = sum.map(|s| s / count as f32);
            }
        }
        poisson_blend(
            &fixed,
            &Plane::filled(self.cw, self.ch, [0.0; C]),
            &Plane::from_vec(self.cw, self.ch, self.unknown.clone()),
        )
    }

    /// Bilinear weights at pixel `l` over the centres of the cells around it
    /// (clamped to the grid): `(cell, weight)`, the weights of unknown cells
    /// only, renormalized; None where they do not surround it.
    fn weights(&self, region: &Region, l: usize) -> Option<[(usize, f32); 4]> {
        let k = region.k as f32;
        let u = ((l % region.w) as f32 + 0.5) / k - 0.5;
        let v = ((l / region.w) as f32 + 0.5) / k - 0.5;
        let (i, j) = (u.floor(), v.floor());
        let (fu, fv) = (u - i, v - j);
        let mut out = [(0, 0.0); 4];
        let mut total = 0.0;
        for (slot, (di, dj, wt)) in [
            (0, 0, (1.0 - fu) * (1.0 - fv)),
            (1, 0, fu * (1.0 - fv)),
            (0, 1, (1.0 - fu) * fv),
            (1, 1, fu * fv),
        ]
        .into_iter()
        .enumerate()
        {
            // Past the grid's edge (the image's) the edge cell stands in.
            let ci = (i as isize + di).clamp(0, self.cw as isize - 1) as usize;
            let cj = (j as isize + dj).clamp(0, self.ch as isize - 1) as usize;
            if wt == 0.0 {
                continue;
            }
            let c = cj * self.cw + ci;
            if self.unknown[c] {
                out[slot] = (c, wt);
                total += wt;
            }
        }
        (total > 0.999).then(|| out.map(|(c, wt)| (c, wt / total)))
    }

    fn surround(&self, region: &Region, l: usize) -> bool {
        self.weights(region, l).is_some()
    }

    fn interpolate<const C: usize>(&self, region: &Region, coarse: &Plane<[f32; C]>, l: usize) -> Option<[f32; C]> {
        let weights = self.weights(region, l)?;
        let mut acc = [0.0f32; C];
        for (c, wt) in weights {
            (0..C).for_each(|q| acc[q] += wt * coarse.data[c][q]);
        }
        Some(acc)
    }
}

/// The 5-point Laplace equation on the band's pixels, with Dirichlet values
/// at their other neighbours (a neighbour past the region's edge — the
/// image's, where the mask touches it — dropped, as in [`poisson_blend`]).
struct Band {
    /// Per unknown: its unknown neighbours' indices, `u32::MAX` for none.
    nbrs: Vec<[u32; 4]>,
    /// Per unknown: how many neighbours it has.
    diag: Vec<f32>,
    /// `(unknown, pixel)`: a neighbour whose value is held.
    dirichlet: Vec<(usize, usize)>,
    /// The unknowns, by pixel.
    unknown: Vec<usize>,
    /// The mask's pixels off the band next to it (sorted): held to the
    /// cells' membrane.
    held: Vec<usize>,
}

impl Band {
    fn new(unknown: &[usize], mask: &[bool], region: &Region) -> Self {
        let mut index = vec![u32::MAX; region.w * region.h];
        for (i, &l) in unknown.iter().enumerate() {
            index[l] = i as u32;
        }
        let mut nbrs = vec![[u32::MAX; 4]; unknown.len()];
        let mut diag = vec![0.0f32; unknown.len()];
        let mut dirichlet = Vec::new();
        for (i, &l) in unknown.iter().enumerate() {
            for (slot, q) in region.neighbours(l).into_iter().enumerate() {
                let Some(q) = q else { continue };
                diag[i] += 1.0;
                match index[q] {
                    u32::MAX => dirichlet.push((i, q)),
                    j => nbrs[i][slot] = j,
                }
            }
        }
        let mut held: Vec<usize> = dirichlet.iter().map(|&(_, q)| q).filter(|&q| mask[q]).collect();
        held.sort_unstable();
        held.dedup();
        Self {
            nbrs,
            diag,
            dirichlet,
            unknown: unknown.to_vec(),
            held,
        }
    }

    /// The band's values for the held ones in `d` (every neighbour off the
    /// band is known: outside the mask its boundary value, inside the
    /// cells'), by Jacobi-preconditioned conjugate gradients from `d`'s own
    /// guess where it has one (an earlier round's). In the unknowns' order.
    fn solve<const C: usize>(&self, d: &[Option<[f32; C]>]) -> Vec<[f32; C]> {
        let n = self.unknown.len();
        let mut b = vec![[0.0f32; C]; n];
        for &(i, q) in &self.dirichlet {
            let v = d[q].expect("a held neighbour has a value");
            (0..C).for_each(|c| b[i][c] += v[c]);
        }
        let mut x: Vec<[f32; C]> = self.unknown.iter().map(|&l| d[l].unwrap_or([0.0; C])).collect();
        let apply = |v: &[[f32; C]], out: &mut [[f32; C]]| {
            for i in 0..n {
                let mut s = v[i].map(|a| a * self.diag[i]);
                for &j in self.nbrs[i].iter().filter(|&&j| j != u32::MAX) {
                    (0..C).for_each(|c| s[c] -= v[j as usize][c]);
                }
                out[i] = s;
            }
        };
        let dot = |a: &[[f32; C]], z: &[[f32; C]]| -> [f64; C] {
            let mut s = [0.0f64; C];
            for (a, z) in a.iter().zip(z) {
                (0..C).for_each(|c| s[c] += f64::from(a[c]) * f64::from(z[c]));
            }
            s
        };
        let precondition = |r: &[[f32; C]], z: &mut Vec<[f32; C]>| {
            z.clear();
            z.extend(r.iter().zip(&self.diag).map(|(r, &d)| r.map(|v| v / d)));
        };
        let mut q = vec![[0.0f32; C]; n];
        apply(&x, &mut q);
        let mut r: Vec<[f32; C]> = b
            .iter()
            .zip(&q)
            .map(|(b, q)| std::array::from_fn(|c| b[c] - q[c]))
            .collect();
        let mut z = Vec::with_capacity(n);
        precondition(&r, &mut z);
        let mut rz = dot(&r, &z);
        let mut p = z.clone();
        for _ in 0..BAND_ITERATIONS {
            apply(&p, &mut q);
            let pq = dot(&p, &q);
            let alpha: [f32; C] = std::array::from_fn(|c| if pq[c] > 0.0 { (rz[c] / pq[c]) as f32 } else { 0.0 });
            let mut change = 0.0f32;
            for i in 0..n {
                for c in 0..C {
                    let step = alpha[c] * p[i][c];
                    x[i][c] += step;
                    r[i][c] -= alpha[c] * q[i][c];
                    change = change.max(step.abs());
                }
            }
            if change.is_nan() || change < TOLERANCE / 10.0 {
                break;
            }
            precondition(&r, &mut z);
            let rz_next = dot(&r, &z);
            let beta: [f32; C] = std::array::from_fn(|c| if rz[c] > 0.0 { (rz_next[c] / rz[c]) as f32 } else { 0.0 });
            rz = rz_next;
            for (p, z) in p.iter_mut().zip(&z) {
                *p = std::array::from_fn(|c| z[c] + beta[c] * p[c]);
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poisson::tests::{ellipse, max_diff, textured};

    #[test]
    fn the_coarse_membrane_matches_the_full_solve() {
        // A face-sized blob on textured, noisy planes: the boundary values
        // are rough, the membrane inside smooth.
        let (w, h) = (420, 380);
        let (dst, src) = (textured(w, h, 8), textured(w, h, 9));
        let blob = ellipse(w, h, (200.0, 190.0), (150.0, 170.0));
        let notch = ellipse(w, h, (330.0, 200.0), (40.0, 30.0));
        let mask = Plane::from_vec(
            w,
            h,
            blob.data.iter().zip(&notch.data).map(|(&b, &n)| b && !n).collect(),
        );
        let full = poisson_blend(&dst, &src, &mask);
        for k in [2, 3, 5] {
            let coarse = poisson_blend_coarse(&dst, &src, &mask, k);
            let diffs: Vec<f32> = full
                .data
                .iter()
                .zip(&coarse.data)
                .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
                .collect();
            let mean = diffs.iter().sum::<f32>() / diffs.len() as f32;
            let max = diffs.iter().copied().fold(0.0, f32::max);
            assert!(mean < 0.02 && max < 0.25, "k = {k}: mean |Δ| {mean}, max {max}");
            for p in 0..w * h {
                if !mask.data[p] {
                    assert_eq!(coarse.data[p], dst.data[p]);
                }
            }
        }
        // And on the image's border (Neumann there), and k = 1 is the full solve.
        let corner = ellipse(w, h, (30.0, 40.0), (120.0, 100.0));
        assert!(
            max_diff(
                &poisson_blend_coarse(&dst, &src, &corner, 3),
                &poisson_blend(&dst, &src, &corner)
            ) < 0.25
        );
        assert_eq!(poisson_blend_coarse(&dst, &src, &mask, 1), full);
    }
}
