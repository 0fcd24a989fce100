//! bgFusing (§6.1, "Compositing"): the rendered, detail-enhanced face I^f_c
//! fused with the 3D-aware warp of the photo I^b_c. A graph cut (Dale et al.
//! 2011, Kwatra et al. 2003) picks the seam in a band along the edge of where
//! the face is valid, running where the two images agree; Poisson blending
//! then pastes the face's gradients inside the seam, giving I^c_c. A large
//! face's seam is cut first on a coarser grid, then again at full resolution
//! only near that seam (a banded cut): its course is low-frequency, its exact
//! pixels are not, and the full cut of a 1,100-px face took over a second.

use caric_imaging::graphcut::{GraphCutError, grid_cut};
use caric_imaging::poisson_coarse::poisson_blend_coarse;
use caric_imaging::{Plane, Rect};

/// How wide the seam's band is and how much a seam's length costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusingParams {
    /// Band width as a fraction of the face's size (√ of `fg_mask`'s area):
    /// at 0.08 a 380×480 face gets a band of about 30 px.
    pub band: f32,
    /// Cost of each edge the seam crosses on top of the colour differences
    /// (grey levels): where the images agree everywhere, the shortest seam.
    pub seam_cost: f32,
    /// Longest side (pixels) of the face's box the seam is cut at: a larger
    /// face is cut on a grid k× coarser, k = ⌈side / cut_size⌉ (the seam's
    /// course is low-frequency; the Poisson blend stays at full resolution).
    pub cut_size: usize,
}

impl Default for FusingParams {
    /// A 1,100-px face's cut took 0.7 s at full resolution.
    fn default() -> Self {
        Self {
            band: 0.08,
            seam_cost: 1.0,
            cut_size: 400,
        }
    }
}

/// I^c_c and the seam's choice.
#[derive(Debug, Clone, PartialEq)]
pub struct Fused {
    /// `Plane<[f32; 3]>` W×H, 0–255.
    pub image: Plane<[f32; 3]>,
    /// `Plane<bool>` W×H: the cut's foreground side, where the face's
    /// gradients were pasted; its edge is the seam.
    pub foreground: Plane<bool>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FusingError {
    #[error("{plane} is {got_width}×{got_height}, but the photo is {width}×{height}")]
    SizeMismatch {
        plane: &'static str,
        got_width: usize,
        got_height: usize,
        width: usize,
        height: usize,
    },
    #[error("the face mask is empty")]
    EmptyFace,
    #[error("band {band} and seam cost {seam_cost} must be finite and ≥ 0, the cut size {cut_size} ≥ 1")]
    InvalidParams { band: f32, seam_cost: f32, cut_size: usize },
    #[error("seam: {0}")]
    Cut(#[from] GraphCutError),
}

/// Fuses `fg` (I^f_c, valid where `fg_mask`) into `bg` (I^b_c, valid
/// everywhere); `keep_bg` marks pixels that must come from `bg` (the eyes and
/// the mouth's interior, which the rendered face does not show well). All
/// planes W×H.
///
/// The face region is `fg_mask` less `keep_bg`. Pixels outside it are forced
/// to the background, pixels farther than the band width inside it to the
/// foreground; the band between is cut with edge cost
/// `|fg − bg|(p) + |fg − bg|(q) + seam_cost` (Euclidean RGB norms; a pixel
/// outside `fg_mask` counts its neighbour's difference twice, as its own fg
/// is not valid). Then `poisson_blend(bg, src, foreground)` with src = fg on
/// the face region and bg elsewhere, clamped to 0–255.
pub fn bg_fusing(
    fg: &Plane<[f32; 3]>,
    fg_mask: &Plane<bool>,
    bg: &Plane<[f32; 3]>,
    keep_bg: &Plane<bool>,
    params: &FusingParams,
) -> Result<Fused, FusingError> {
    let (w, h) = bg.size();
    let sizes = [
        ("fg", fg.size()),
        ("fg_mask", fg_mask.size()),
        ("keep_bg", keep_bg.size()),
    ];
    if let Some((plane, (got_width, got_height))) = sizes.into_iter().find(|&(_, got)| got != (w, h)) {
        return Err(FusingError::SizeMismatch {
            plane,
            got_width,
            got_height,
            width: w,
            height: h,
        });
    }
    if !(params.band >= 0.0
        && params.band.is_finite()
        && params.seam_cost >= 0.0
        && params.seam_cost.is_finite()
        && params.cut_size >= 1)
    {
        return Err(FusingError::InvalidParams {
            band: params.band,
            seam_cost: params.seam_cost,
            cut_size: params.cut_size,
        });
    }
    let area = fg_mask.data.iter().filter(|&&m| m).count();
    let face = Plane::from_vec(
        w,
        h,
        fg_mask.data.iter().zip(&keep_bg.data).map(|(&m, &k)| m && !k).collect(),
    );
    // The cut happens inside the face's box and a ring of one pixel.
    let Rect { x0, y0, x1, y1 } = Rect::bounding(&face).ok_or(FusingError::EmptyFace)?;
    let (x0, y0, x1, y1) = (
        x0.saturating_sub(1),
        y0.saturating_sub(1),
        (x1 + 1).min(w),
        (y1 + 1).min(h),
    );
    let (bw, bh) = (x1 - x0, y1 - y0);
    // Per pixel of the box: inside the face, and |fg − bg| where fg is valid.
    let at = |i: usize| (y0 + i / bw) * w + x0 + i % bw;
    let face_box: Vec<bool> = (0..bw * bh).map(|i| face.data[at(i)]).collect();
    let diff: Vec<Option<f32>> = (0..bw * bh)
        .map(|i| {
            let p = at(i);
            fg_mask.data[p].then(|| {
                (0..3)
                    .map(|q| (fg.data[p][q] - bg.data[p][q]).powi(2))
                    .sum::<f32>()
                    .sqrt()
            })
        })
        .collect();
    let band = (params.band * (area as f32).sqrt()).max(1.0);
    // A large face is cut first on cells of k×k pixels (a cell is face where
    // all its pixels are; its difference is their mean), then again at full
    // resolution only within a cell of that seam, the rest fixed to its side.
    let k = bw.max(bh).div_ceil(params.cut_size).max(1);
    let fixed = if k == 1 {
        vec![None; bw * bh]
    } else {
        let (cw, ch) = (bw.div_ceil(k), bh.div_ceil(k));
        let cell_of = |i: usize| (i / bw / k) * cw + (i % bw) / k;
        let mut cell_face = vec![true; cw * ch];
        let mut sums = vec![(0.0f32, 0usize); cw * ch];
        for i in 0..bw * bh {
            let c = cell_of(i);
            cell_face[c] &= face_box[i];
            if let Some(d) = diff[i] {
                sums[c] = (sums[c].0 + d, sums[c].1 + 1);
            }
        }
        let cell_diff: Vec<Option<f32>> = sums.iter().map(|&(s, n)| (n > 0).then(|| s / n as f32)).collect();
        let coarse = seam_cut(
            cw,
            ch,
            &cell_face,
            &cell_diff,
            band / k as f32,
            params.seam_cost,
            &vec![None; cw * ch],
        )?;
        // A cell is settled when its 3×3 neighbourhood is all on its side.
        let settled = |c: usize| {
            let (cx, cy) = ((c % cw) as isize, (c / cw) as isize);
            (-1..=1).all(|dy| {
                (-1..=1).all(|dx| {
                    let (nx, ny) = (cx + dx, cy + dy);
                    nx < 0
                        || ny < 0
                        || nx >= cw as isize
                        || ny >= ch as isize
                        || coarse[ny as usize * cw + nx as usize] == coarse[c]
                })
            })
        };
        let settled: Vec<Option<bool>> = (0..cw * ch).map(|c| settled(c).then_some(coarse[c])).collect();
        (0..bw * bh).map(|i| settled[cell_of(i)]).collect()
    };
    let source_side = seam_cut(bw, bh, &face_box, &diff, band, params.seam_cost, &fixed)?;
    let mut foreground = Plane::filled(w, h, false);
    for (i, &s) in source_side.iter().enumerate() {
        foreground.data[at(i)] = s;
    }
    // The guidance field is fg's gradient where fg is valid; across the
    // seam to a pixel where it is not (outside fg_mask, in an eye), bg
    // stands in for it, or the black there would glow through the blend.
    let src = Plane::from_vec(
        w,
        h,
        fg.data
            .iter()
            .zip(&bg.data)
            .zip(&face.data)
            .map(|((&f, &b), &valid)| if valid { f } else { b })
            .collect(),
    );
    let mut image = poisson_blend_coarse(bg, &src, &foreground, k);
    for c in image.data.iter_mut().flatten() {
        *c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 255.0) };
    }
    Ok(Fused { image, foreground })
}

/// Anti-aliases the outline of the openings (the pixels whose `cover`, the
/// openings' share of each pixel, is at least a half: `keep_bg`): the cut
/// and the blend take a pixel whole from the face or from `bg`, so a slanted
/// lip or eyelid stood in steps a pixel high against the teeth or the eye.
/// Each face pixel the outline crosses (`0 < cover < ½`) takes `2 · cover`
/// of `bg`, rising to all of it where the opening's own pixels begin: the
/// ramp lies on the face's side, and the opening's pixels stay `bg`'s own.
/// All planes W×H.
pub fn blend_outline(image: &mut Plane<[f32; 3]>, bg: &Plane<[f32; 3]>, cover: &Plane<f32>) {
    for ((px, &b), &c) in image.data.iter_mut().zip(&bg.data).zip(&cover.data) {
        if c > 0.0 && c < 0.5 {
            let t = 2.0 * c;
            *px = std::array::from_fn(|k| (1.0 - t) * px[k] + t * b[k]);
        }
    }
}

/// The min cut of a `w×h` grid: pixels outside `face` on the sink's side,
/// those deeper than `band` inside it on the source's, the `fixed` ones on
/// their given side, the rest by the cheapest seam, each edge costing
/// `|fg − bg|(p) + |fg − bg|(q) + seam_cost` from `diff` (a pixel without a
/// valid fg counts its neighbour's difference twice). True: the source side.
fn seam_cut(
    w: usize,
    h: usize,
    face: &[bool],
    diff: &[Option<f32>],
    band: f32,
    seam_cost: f32,
    fixed: &[Option<bool>],
) -> Result<Vec<bool>, FusingError> {
    let depth = distance_inside(&Plane::from_vec(w, h, face.to_vec()));
    let edge = |a: usize, b: usize| {
        seam_cost
            + match (diff[a], diff[b]) {
                (Some(da), Some(db)) => da + db,
                (Some(d), None) | (None, Some(d)) => 2.0 * d,
                (None, None) => 0.0,
            }
    };
    // The side a pixel is held to, if any: fixed, outside the face (bg), or
    // deeper inside than the band (face).
    let pinned: Vec<Option<bool>> = (0..w * h)
        .map(|i| {
            fixed[i]
                .or((!face[i]).then_some(false))
                .or((depth.data[i] > band).then_some(true))
        })
        .collect();
    // A pinned pixel whose 4 neighbours are pinned to its side never borders
    // the cut: it is left out of the graph (no capacities), so the max-flow's
    // trees do not grow through the whole of the held regions.
    let neighbours = |i: usize| {
        let (x, y) = (i % w, i / w);
        [
            (x > 0).then(|| i - 1),
            (x + 1 < w).then(|| i + 1),
            (y > 0).then(|| i - w),
            (y + 1 < h).then(|| i + w),
        ]
    };
    let inert: Vec<bool> = (0..w * h)
        .map(|i| pinned[i].is_some() && neighbours(i).iter().flatten().all(|&n| pinned[n] == pinned[i]))
        .collect();
    let plane = |f: &dyn Fn(usize) -> f32| Plane::from_vec(w, h, (0..w * h).map(f).collect());
    let terminal = |i: usize, side: bool| {
        if !inert[i] && pinned[i] == Some(side) {
            f32::INFINITY
        } else {
            0.0
        }
    };
    let link = |a: usize, b: usize| if inert[a] || inert[b] { 0.0 } else { edge(a, b) };
    let source = plane(&|i| terminal(i, true));
    let sink = plane(&|i| terminal(i, false));
    let right = plane(&|i| if i % w + 1 < w { link(i, i + 1) } else { 0.0 });
    let down = plane(&|i| if i + w < w * h { link(i, i + w) } else { 0.0 });
    let cut = grid_cut(&source, &sink, &right, &down)?.source_side.data;
    Ok(cut.iter().zip(&pinned).map(|(&s, &p)| p.unwrap_or(s)).collect())
}

/// Chamfer distance (steps 1 and √2, two passes) from each pixel of `mask` to
/// the nearest pixel outside it, the plane's edge counting as outside; 0
/// outside the mask.
fn distance_inside(mask: &Plane<bool>) -> Plane<f32> {
    let (w, h) = (mask.width, mask.height);
    let mut d: Vec<f32> = mask.data.iter().map(|&m| if m { f32::INFINITY } else { 0.0 }).collect();
    let at = |d: &[f32], x: isize, y: isize| {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            0.0
        } else {
            d[y as usize * w + x as usize]
        }
    };
    let steps = [
        (-1, 0, 1.0),
        (0, -1, 1.0),
        (-1, -1, std::f32::consts::SQRT_2),
        (1, -1, std::f32::consts::SQRT_2),
    ];
    for forward in [true, false] {
        for j in 0..h {
            let y = if forward { j } else { h - 1 - j };
            for i in 0..w {
                let x = if forward { i } else { w - 1 - i };
                let p = y * w + x;
                if d[p] == 0.0 {
                    continue;
                }
                let sign = if forward { 1 } else { -1 };
                let best = steps
                    .iter()
                    .map(|&(dx, dy, c)| at(&d, x as isize + sign * dx, y as isize + sign * dy) + c)
                    .fold(d[p], f32::min);
                d[p] = best;
            }
        }
    }
    Plane::from_vec(w, h, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 220;
    const H: usize = 180;

    fn ellipse((cx, cy): (f32, f32), (rx, ry): (f32, f32)) -> Plane<bool> {
        Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| {
                    let (x, y) = ((p % W) as f32 + 0.5 - cx, (p / W) as f32 + 0.5 - cy);
                    (x / rx).powi(2) + (y / ry).powi(2) <= 1.0
                })
                .collect(),
        )
    }

    fn or(a: &Plane<bool>, b: &Plane<bool>) -> Plane<bool> {
        Plane::from_vec(W, H, a.data.iter().zip(&b.data).map(|(&p, &q)| p || q).collect())
    }

    fn photo(phase: f32) -> Plane<[f32; 3]> {
        Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| {
                    let (x, y) = ((p % W) as f32, (p / W) as f32);
                    [
                        120.0 + 70.0 * (0.05 * x + phase).sin(),
                        90.0 + 0.5 * y,
                        160.0 + 50.0 * (0.04 * (x - y) - phase).cos(),
                    ]
                })
                .collect(),
        )
    }

    /// fg, mask, bg, eyes.
    type Scene = (Plane<[f32; 3]>, Plane<bool>, Plane<[f32; 3]>, Plane<bool>);

    /// A face mask, two eyes to keep from bg, a bg and an fg that differs
    /// from it inside the face (brighter, and with other stripes).
    fn scene() -> Scene {
        let mask = ellipse((110.0, 90.0), (60.0, 75.0));
        let eyes = or(
            &ellipse((88.0, 75.0), (10.0, 6.0)),
            &ellipse((132.0, 75.0), (10.0, 6.0)),
        );
        let bg = photo(0.0);
        let other = photo(1.3);
        let fg = Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| {
                    if mask.data[p] {
                        other.data[p].map(|c| c + 15.0)
                    } else {
                        [0.0; 3]
                    }
                })
                .collect(),
        );
        (fg, mask, bg, eyes)
    }

    #[test]
    fn the_foreground_stays_inside_the_mask_and_off_the_kept_pixels() {
        let (fg, mask, bg, eyes) = scene();
        let fused = bg_fusing(&fg, &mask, &bg, &eyes, &FusingParams::default()).unwrap();
        let count = fused.foreground.data.iter().filter(|&&f| f).count();
        assert!(count > 0);
        for p in 0..W * H {
            if fused.foreground.data[p] {
                assert!(mask.data[p] && !eyes.data[p], "pixel {p}");
            }
        }
        // The band is about 0.08·√area ≈ 9 px: the seam lies within it, so
        // the core of the face is foreground.
        let core = ellipse((110.0, 90.0), (45.0, 58.0));
        let near_eyes = or(
            &ellipse((88.0, 75.0), (22.0, 18.0)),
            &ellipse((132.0, 75.0), (22.0, 18.0)),
        );
        for p in 0..W * H {
            if core.data[p] && !near_eyes.data[p] {
                assert!(fused.foreground.data[p], "core pixel {p} is not foreground");
            }
        }
    }

    #[test]
    fn the_result_is_the_photos_size_finite_in_range_and_bg_far_from_the_face() {
        let (fg, mask, bg, eyes) = scene();
        let fused = bg_fusing(&fg, &mask, &bg, &eyes, &FusingParams::default()).unwrap();
        assert_eq!((fused.image.width, fused.image.height), (W, H));
        assert!(
            fused
                .image
                .data
                .iter()
                .flatten()
                .all(|c| c.is_finite() && (0.0..=255.0).contains(c))
        );
        let grown = ellipse((110.0, 90.0), (63.0, 78.0));
        for p in 0..W * H {
            if !grown.data[p] {
                assert_eq!(fused.image.data[p], bg.data[p].map(|c| c.clamp(0.0, 255.0)));
            }
            if eyes.data[p] {
                assert_eq!(
                    fused.image.data[p],
                    bg.data[p].map(|c| c.clamp(0.0, 255.0)),
                    "an eye pixel changed"
                );
            }
        }
        // Inside the face the face's gradients were pasted: it is not bg.
        let p = 130 * W + 110;
        assert!((0..3).any(|k| (fused.image.data[p][k] - bg.data[p][k]).abs() > 1.0));
    }

    #[test]
    fn where_fg_equals_bg_the_result_is_bg() {
        let (_, mask, bg, eyes) = scene();
        // As a render gives it: black wherever it is not valid (outside the
        // mask and in the eyes), which must not leak into the blend.
        let valid = |p: usize| mask.data[p] && !eyes.data[p];
        let fg = Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| if valid(p) { bg.data[p] } else { [0.0; 3] })
                .collect(),
        );
        for fg in [&bg, &fg] {
            let fused = bg_fusing(fg, &mask, &bg, &eyes, &FusingParams::default()).unwrap();
            for (a, b) in fused.image.data.iter().zip(&bg.data) {
                for k in 0..3 {
                    assert!((a[k] - b[k].clamp(0.0, 255.0)).abs() < 1e-2, "{a:?} vs {b:?}");
                }
            }
        }
    }

    #[test]
    fn the_seam_runs_where_fg_and_bg_agree() {
        // fg equals bg except on a ring near the mask's edge and a disc in
        // the middle: the cut should go inside the ring (cheap there), so no
        // ring pixel is foreground.
        let (_, mask, bg, none) = scene();
        let none = none.map(|_| false);
        let ring = Plane::from_vec(
            W,
            H,
            mask.data
                .iter()
                .zip(&ellipse((110.0, 90.0), (56.0, 71.0)).data)
                .map(|(&m, &inner)| m && !inner)
                .collect(),
        );
        let fg = Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| if ring.data[p] { [255.0, 0.0, 0.0] } else { bg.data[p] })
                .collect(),
        );
        let fused = bg_fusing(&fg, &mask, &bg, &none, &FusingParams::default()).unwrap();
        for p in 0..W * H {
            assert!(
                !(ring.data[p] && fused.foreground.data[p]),
                "ring pixel {p} is foreground"
            );
        }
        // With the ring cut away, fg = bg on the foreground: the result is bg.
        for (a, b) in fused.image.data.iter().zip(&bg.data) {
            assert!((0..3).all(|k| (a[k] - b[k].clamp(0.0, 255.0)).abs() < 1e-2));
        }
    }

    #[test]
    fn a_cut_on_a_coarser_grid_still_avoids_the_ring_and_stays_in_the_face() {
        // The ring scene cut on cells of 3×3 pixels (cut_size 50 for a box
        // of about 150): the same properties as at full resolution.
        let (_, mask, bg, eyes) = scene();
        let ring = Plane::from_vec(
            W,
            H,
            mask.data
                .iter()
                .zip(&ellipse((110.0, 90.0), (52.0, 67.0)).data)
                .map(|(&m, &inner)| m && !inner)
                .collect(),
        );
        let fg = Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| if ring.data[p] { [255.0, 0.0, 0.0] } else { bg.data[p] })
                .collect(),
        );
        let coarse = FusingParams {
            cut_size: 50,
            ..FusingParams::default()
        };
        let fused = bg_fusing(&fg, &mask, &bg, &eyes, &coarse).unwrap();
        let full = bg_fusing(&fg, &mask, &bg, &eyes, &FusingParams::default()).unwrap();
        let count = |f: &Fused| f.foreground.data.iter().filter(|&&b| b).count() as f32;
        assert!(
            count(&fused) > 0.8 * count(&full),
            "{} vs {} foreground pixels",
            count(&fused),
            count(&full)
        );
        // The seam lies within a cell of where it would run: no foreground
        // deeper than 3 px into the ring, none outside the face.
        let inner = ellipse((110.0, 90.0), (55.0, 70.0));
        for p in 0..W * H {
            let fg_here = fused.foreground.data[p];
            assert!(
                !(fg_here && ((ring.data[p] && !inner.data[p]) || !mask.data[p] || eyes.data[p])),
                "pixel {p}"
            );
        }
        let off: f32 = fused
            .image
            .data
            .iter()
            .zip(&bg.data)
            .map(|(a, b)| (0..3).map(|k| (a[k] - b[k].clamp(0.0, 255.0)).abs()).sum::<f32>())
            .sum();
        assert!(
            off / (3 * W * H) as f32 <= 0.5,
            "mean difference from bg {}",
            off / (3 * W * H) as f32
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let (fg, mask, bg, eyes) = scene();
        let small = Plane::filled(3, 3, false);
        assert_eq!(
            bg_fusing(&fg, &small, &bg, &eyes, &FusingParams::default()).unwrap_err(),
            FusingError::SizeMismatch {
                plane: "fg_mask",
                got_width: 3,
                got_height: 3,
                width: W,
                height: H
            }
        );
        let empty = mask.map(|_| false);
        assert_eq!(
            bg_fusing(&fg, &empty, &bg, &eyes, &FusingParams::default()).unwrap_err(),
            FusingError::EmptyFace
        );
        let bad = FusingParams {
            band: f32::NAN,
            ..FusingParams::default()
        };
        assert!(matches!(
            bg_fusing(&fg, &mask, &bg, &eyes, &bad).unwrap_err(),
            FusingError::InvalidParams { .. }
        ));
    }

    #[test]
    fn chamfer_distance_of_a_square() {
        let d = distance_inside(&Plane::filled(7, 7, true));
        assert_eq!(*d.get(0, 0), 1.0);
        assert_eq!(*d.get(3, 3), 4.0);
        assert_eq!(*d.get(1, 3), 2.0);
    }

    #[test]
    fn the_outline_ramps_into_the_opening_on_the_face_s_side() {
        let (w, h) = (4, 1);
        let mut image = Plane::filled(w, h, [100.0f32; 3]);
        let bg = Plane::filled(w, h, [200.0f32; 3]);
        let cover = Plane::from_vec(w, h, vec![0.0, 0.25, 0.5, 0.9]);
        // Inside the opening `image` is already bg's.
        image.data[2] = bg.data[2];
        image.data[3] = bg.data[3];
        blend_outline(&mut image, &bg, &cover);
        let got: Vec<f32> = image.data.iter().map(|p| p[0]).collect();
        assert_eq!(got, [100.0, 150.0, 200.0, 200.0]);
    }
}
