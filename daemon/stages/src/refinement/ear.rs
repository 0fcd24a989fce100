//! Sketch-based ear editing (§6.2, after Eitz et al. 2007): the face mesh
//! does not reach the ears, so the user traces an ear's outline and redraws
//! it, and the image around it is deformed as rigidly as possible so that
//! the traced curve lands on the redrawn one.
//!
//! The two polylines correspond by arc length. The deformation is
//! 3dWarping's 2D grid warp ([`warp_2d`]: ARAP on a regular triangulation,
//! resampled through the rasterizer) on a crop around both curves; the
//! crop's border is fixed, so the deformation fades out towards it and
//! nothing beyond it moves.

use super::{RefinementError, bounds, check_points};
use crate::warping_3d::{WarpOptions, warp_2d};
use caric_imaging::{Plane, Rect};

/// Spacing of the corresponding points along the curves, px: a few per
/// grid cell, so the warp follows the whole curve, not a few points of it.
const SPACING: f32 = 2.0;

/// At most this many corresponding points (a curve of 2,000 px).
const MAX_POINTS: usize = 1000;

/// The crop's margin around both curves: at least this, px...
const MIN_MARGIN: f32 = 24.0;

/// ...and at least this many times the largest displacement, so that the
/// fixed border is far enough for the deformation to fade smoothly.
const MARGIN_PER_SHIFT: f32 = 4.0;

/// `image` (W×H, 0–255) deformed so that `traced: #P×2` (the ear's outline
/// as the user traced it, px) moves onto `redrawn: #Q×2` (the outline they
/// want), point for point by arc length, the surroundings as rigidly as
/// possible. Pixels farther than a margin (24 px, or four times the largest
/// displacement if more) from both curves' bounding box are left exactly as
/// they were.
pub fn ear_edit(
    image: &Plane<[f32; 3]>,
    traced: &[[f32; 2]],
    redrawn: &[[f32; 2]],
) -> Result<Plane<[f32; 3]>, RefinementError> {
    let longest = check_outlines(traced, redrawn, image.width, image.height)?;
    let n = ((longest / SPACING).ceil() as usize + 1).min(MAX_POINTS);
    let (from, to) = (resample_by_arc_length(traced, n), resample_by_arc_length(redrawn, n));

    let shift = from
        .iter()
        .zip(&to)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f32::max);
    let margin = MIN_MARGIN.max(MARGIN_PER_SHIFT * shift);
    let (lo, hi) = bounds(&[from.as_slice(), to.as_slice()].concat());
    let region = Rect::covering(
        [lo[0] - margin, lo[1] - margin],
        [hi[0] + margin, hi[1] + margin],
        image.width,
        image.height,
    )
    .expect("a margin around points of the image holds pixels");
    let local = |c: &[[f32; 2]]| {
        c.iter()
            .map(|p| [p[0] - region.x0 as f32, p[1] - region.y0 as f32])
            .collect::<Vec<_>>()
    };
    // About 24 cells across the region: fine enough to bend around an ear,
    // a few hundred unknowns.
    let extent = region.width().max(region.height()) as f32;
    let options = WarpOptions {
        cell: (extent / 24.0).clamp(4.0, 16.0),
        iterations: 4,
        ..Default::default()
    };
    let warped = warp_2d(&image.crop(region), &local(&from), &local(&to), &options)?;

    let mut out = image.clone();
    out.paste(region, &warped);
    Ok(out)
}

/// What [`ear_edit`] asks of its outlines in a `width × height` image (at
/// least 2 finite points each, inside it, of some length), checked without
/// the warp; the longer outline's length.
pub fn check_outlines(
    traced: &[[f32; 2]],
    redrawn: &[[f32; 2]],
    width: usize,
    height: usize,
) -> Result<f32, RefinementError> {
    let mut longest = 0.0f32;
    for (what, curve) in [("traced", traced), ("redrawn", redrawn)] {
        check_points(what, curve, 2)?;
        let outside = |p: &[f32; 2]| !(p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= width as f32 && p[1] <= height as f32);
        if let Some(k) = curve.iter().position(outside) {
            return Err(RefinementError::OutsideImage { what, k, width, height });
        }
        let length = arc_lengths(curve)[curve.len() - 1];
        if length == 0.0 {
            return Err(RefinementError::ZeroLength { what });
        }
        longest = longest.max(length);
    }
    Ok(longest)
}

/// `#P`: the arc length at each point of `points: #P×2`, from 0.
fn arc_lengths(points: &[[f32; 2]]) -> Vec<f32> {
    let mut s = 0.0;
    std::iter::once(0.0)
        .chain(points.windows(2).map(|w| {
            s += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            s
        }))
        .collect()
}

/// `n ≥ 2` points spaced evenly by arc length along the polyline `points:
/// #P×2` (of non-zero length), from its first point to its last.
fn resample_by_arc_length(points: &[[f32; 2]], n: usize) -> Vec<[f32; 2]> {
    let s = arc_lengths(points);
    let total = s[s.len() - 1];
    let mut seg = 0;
    (0..n)
        .map(|k| {
            let at = total * k as f32 / (n - 1) as f32;
            while seg + 2 < s.len() && s[seg + 1] < at {
                seg += 1;
            }
            let (a, b) = (points[seg], points[seg + 1]);
            let len = s[seg + 1] - s[seg];
            let t = if len > 0.0 {
                ((at - s[seg]) / len).clamp(0.0, 1.0)
            } else {
                0.0
            };
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 240;
    const H: usize = 200;

    /// Texture everywhere, and a dark disc of radius 3 at `dot`, to track.
    fn image(dot: [f32; 2]) -> Plane<[f32; 3]> {
        let data = (0..W * H)
            .map(|i| {
                let (x, y) = ((i % W) as f32 + 0.5, (i / W) as f32 + 0.5);
                if (x - dot[0]).hypot(y - dot[1]) < 3.0 {
                    [0.0; 3]
                } else {
                    [
                        150.0 + 60.0 * (0.3 * x).sin(),
                        150.0 + 60.0 * (0.23 * y).cos(),
                        128.0 + 50.0 * (0.1 * (x + y)).sin(),
                    ]
                }
            })
            .collect();
        Plane::from_vec(W, H, data)
    }

    /// A half ellipse about `(120, 100)`, like the rim of an ear, 9 points.
    fn rim(grow: f32) -> Vec<[f32; 2]> {
        (0..9)
            .map(|k| (std::f32::consts::PI * (k as f32 / 8.0 - 0.5)).sin_cos())
            .map(|(s, c)| [120.0 + (20.0 + grow) * c, 100.0 + (35.0 + grow) * s])
            .collect()
    }

    fn dark_centroid(img: &Plane<[f32; 3]>) -> [f32; 2] {
        let dark: Vec<usize> = (0..img.data.len())
            .filter(|&i| img.data[i].iter().sum::<f32>() < 60.0)
            .collect();
        assert!(dark.len() > 10, "the dot is lost");
        let n = dark.len() as f32;
        [
            dark.iter().map(|&i| (i % W) as f32 + 0.5).sum::<f32>() / n,
            dark.iter().map(|&i| (i / W) as f32 + 0.5).sum::<f32>() / n,
        ]
    }

    #[test]
    fn arc_length_resampling_spaces_points_evenly_along_the_polyline() {
        let p = resample_by_arc_length(&[[0.0, 0.0], [10.0, 0.0], [10.0, 30.0]], 5);
        let want = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [10.0, 20.0], [10.0, 30.0]];
        for (a, b) in p.iter().zip(&want) {
            assert!((a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4, "{p:?}");
        }
    }

    #[test]
    fn redrawing_the_traced_curve_is_the_identity() {
        let img = image([140.0, 100.0]);
        let out = ear_edit(&img, &rim(0.0), &rim(0.0)).unwrap();
        let worst = out
            .data
            .iter()
            .zip(&img.data)
            .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0, f32::max);
        assert!(worst < 0.5, "{worst}");
    }

    #[test]
    fn an_outline_moved_outward_carries_the_pixels_on_it_and_leaves_far_ones() {
        // The dot sits on the rim's outermost point; the redrawn rim is 10 px
        // farther out everywhere.
        let img = image([140.0, 100.0]);
        let out = ear_edit(&img, &rim(0.0), &rim(10.0)).unwrap();
        let [x, y] = dark_centroid(&out);
        assert!((x - 150.0).abs() < 2.0 && (y - 100.0).abs() < 1.0, "({x}, {y})");
        // Beyond the margin (4 · 10 px around the curves' box), nothing moves.
        for &(px, py) in &[(20, 100), (230, 190), (120, 5)] {
            assert_eq!(out.get(px, py), img.get(px, py), "({px}, {py})");
        }
        assert!(out.data.iter().flatten().all(|c| c.is_finite()));
    }

    #[test]
    fn bad_curves_are_errors() {
        let img = image([140.0, 100.0]);
        let ok = rim(0.0);
        assert_eq!(
            ear_edit(&img, &ok[..1], &ok).unwrap_err(),
            RefinementError::TooFewPoints {
                what: "traced",
                got: 1,
                min: 2
            }
        );
        let mut nan = ok.clone();
        nan[3][0] = f32::NAN;
        assert_eq!(
            ear_edit(&img, &ok, &nan).unwrap_err(),
            RefinementError::NonFinite { what: "redrawn", k: 3 }
        );
        let mut off = ok.clone();
        off[8][1] = -1.0;
        assert_eq!(
            ear_edit(&img, &off, &ok).unwrap_err(),
            RefinementError::OutsideImage {
                what: "traced",
                k: 8,
                width: W,
                height: H
            }
        );
        assert_eq!(
            ear_edit(&img, &ok, &[[5.0, 5.0], [5.0, 5.0]]).unwrap_err(),
            RefinementError::ZeroLength { what: "redrawn" }
        );
    }
}
