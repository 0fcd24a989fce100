//! Mouth region filling (§6.2): a closed mouth that the sketch opens has no
//! content inside; a template, cut from a real photo of an open mouth,
//! gives it teeth, and the opening's inside is painted dark below them,
//! composited with a feathered edge.
//!
//! Both inner-lip loops are read in the mouth's own frame (along the line
//! through its corners, and across it), split into the upper and the lower
//! lip. The template's teeth are carried over at the template's own
//! proportions, hanging from the upper lip as a jaw opening lowers only the
//! lower one; stretching the template to the opening (the first version
//! did, through mean value coordinates) drew teeth as tall as the mouth.

use caric_geometry::polyline2::distance_to_segments;
use caric_imaging::{Border, PhotoLimits, Plane, Rect, decode_photo, luma, polygon_mask, sample_bilinear};
use glam::Vec2;
use rayon::prelude::*;
use serde::Deserialize;

use super::{RefinementError, bounds, check_points};

/// An opening whose mean height (twice its area over its perimeter) is
/// below this, px, counts as a closed mouth: [`mouth_fill`] leaves it alone.
pub const MIN_OPENING_PX: f32 = 2.0;

/// The mouth's inside as a fraction of its lips' colour: deep in the
/// opening, and the tongue (lit a little, the lips' hue).
const DEEP: f32 = 0.16;
const TONGUE: f32 = 0.6;

/// An eye loop with fewer pixels inside says nothing of the photo's whites.
const MIN_EYE_PIXELS: usize = 30;

/// How far outside an opening its lips are sampled, px.
const LIP_RING_PX: f32 = 4.0;

/// Margin around a cut template's contour, as a fraction of the contour's
/// width: room for the bilinear taps and some lip for a reader to see.
const MARGIN: f32 = 0.25;

/// A mouth-interior template: a small image of an open mouth and its inner
/// lip loop, point for point the face mesh's `LipsInner` loop.
#[derive(Debug, Clone, PartialEq)]
pub struct MouthTemplate {
    /// Stable id a client chooses by, e.g. `"obama"`.
    pub id: String,
    /// What it shows, for a menu.
    pub name: String,
    /// `W×H`, 0–255: the inner-mouth region with a margin.
    pub image: Plane<[f32; 3]>,
    /// `#N×2`, px of `image`: the inner-lip loop in `LipsInner` order.
    pub contour: Vec<[f32; 2]>,
}

/// `models/mouth/templates.json`: one entry per template (its provenance
/// fields are for people, and are not read here).
#[derive(Deserialize)]
struct Manifest {
    templates: Vec<ManifestEntry>,
}

#[derive(Deserialize)]
struct ManifestEntry {
    id: String,
    name: String,
    image: String,
    contour: Vec<[f32; 2]>,
}

const MANIFEST: &str = include_str!("../../../../models/mouth/templates.json");

/// The PNG files the manifest names.
const IMAGES: [(&str, &[u8]); 3] = [
    ("obama.png", include_bytes!("../../../../models/mouth/obama.png")),
    ("obama3.png", include_bytes!("../../../../models/mouth/obama3.png")),
    (
        "astronaut.png",
        include_bytes!("../../../../models/mouth/astronaut.png"),
    ),
];

impl MouthTemplate {
    /// The templates shipped in `models/mouth/` (see its README for their
    /// sources), in the manifest's order.
    pub fn bundled() -> Vec<Self> {
        let manifest: Manifest = serde_json::from_str(MANIFEST).expect("the bundled mouth manifest parses");
        manifest
            .templates
            .into_iter()
            .map(|e| {
                let png = IMAGES
                    .iter()
                    .find(|(name, _)| *name == e.image)
                    .expect("every bundled template image is included")
                    .1;
                Self::from_png(e.id, e.name, png, e.contour).expect("the bundled mouth templates are valid")
            })
            .collect()
    }

    /// A template from an encoded image (PNG or any format
    /// [`decode_photo`] reads) and its `contour: #N×2` (px of that image).
    pub fn from_png(id: String, name: String, png: &[u8], contour: Vec<[f32; 2]>) -> Result<Self, RefinementError> {
        let rgb = decode_photo(
            png,
            PhotoLimits {
                min_side: 1,
                ..Default::default()
            },
        )
        .map_err(|e| RefinementError::BadTemplate {
            id: id.clone(),
            reason: e.to_string(),
        })?;
        check_points("template contour", &contour, 3)?;
        Ok(Self {
            id,
            name,
            image: Plane::from_rgb(&rgb),
            contour,
        })
    }

    /// A template cut from `photo` (W×H, 0–255) around its open mouth,
    /// `inner_lips: #N×2` (px, the fitted mesh's `LipsInner` loop): the
    /// loop's bounding box with a margin of a quarter of its width on every
    /// side, clipped to the photo; the contour moves with the cut.
    pub fn cut(
        id: String,
        name: String,
        photo: &Plane<[f32; 3]>,
        inner_lips: &[[f32; 2]],
    ) -> Result<Self, RefinementError> {
        check_points("inner_lips", inner_lips, 3)?;
        let (lo, hi) = bounds(inner_lips);
        let margin = MARGIN * (hi[0] - lo[0]);
        let Some(rect) = Rect::covering(
            [lo[0] - margin, lo[1] - margin],
            [hi[0] + margin, hi[1] + margin],
            photo.width,
            photo.height,
        ) else {
            return Err(RefinementError::OutsideImage {
                what: "inner_lips",
                k: 0,
                width: photo.width,
                height: photo.height,
            });
        };
        let contour = inner_lips
            .iter()
            .map(|p| [p[0] - rect.x0 as f32, p[1] - rect.y0 as f32])
            .collect();
        Ok(Self {
            id,
            name,
            image: photo.crop(rect),
            contour,
        })
    }
}

/// `image` (W×H, 0–255) with an open mouth's interior painted into the
/// opening bounded by `inner_lips: #N×2` (px; M_c's inner-lip loop projected
/// into the image, `LipsInner` order, `N` the template contour's length).
///
/// The interior is built as a jaw opens one: the template's teeth hang from
/// the upper lip at the template's own proportions (scaled by the mouths'
/// widths, not stretched to the opening's height), and where the template's
/// opening ends, the mouth's dark inside takes over (the colour of the lips
/// around it darkened, lighter towards the lower lip's middle where the
/// tongue shows), kept to an oval towards the corners; an opening lower
/// than the template's shows its teeth cut off by the lower lip. The
/// photo's grain goes over both. The blend rises from 0 on the loop to 1 a
/// feather width inside it (a quarter of the opening's mean height, 1–6
/// px), so pixels outside the loop are left exactly as they were. With
/// `white` (the photo's eye whites, [`eye_white`]) the teeth's luma is
/// scaled by the square root of the whites' luma over the template's own
/// teeth's, kept within [0.7, 1]: one gain for all channels, never brightened (teeth in an
/// open mouth are not whiter than the eyes in the same light). An opening whose
/// mean height is below [`MIN_OPENING_PX`] (a closed mouth) gives back
/// `image` unchanged, as does one wholly outside the image.
pub fn mouth_fill(
    image: &Plane<[f32; 3]>,
    inner_lips: &[[f32; 2]],
    template: &MouthTemplate,
    white: Option<[f32; 3]>,
) -> Result<Plane<[f32; 3]>, RefinementError> {
    check_points("inner_lips", inner_lips, 3)?;
    if inner_lips.len() != template.contour.len() {
        return Err(RefinementError::Length {
            what: "inner_lips",
            got: inner_lips.len(),
            expected: template.contour.len(),
        });
    }
    check_points("template contour", &template.contour, 3)?;
    let mut out = image.clone();
    let Some(Rect { x0, y0, x1, y1 }) = opening_window(inner_lips, image.width, image.height) else {
        return Ok(out);
    };
    let (bw, bh) = (x1 - x0, y1 - y0);
    let local: Vec<[f32; 2]> = inner_lips
        .iter()
        .map(|p| [p[0] - x0 as f32, p[1] - y0 as f32])
        .collect();
    let corners = corners(&template.contour);
    let (Some(to), Some(from)) = (Lips::new(&local, corners), Lips::new(&template.contour, corners)) else {
        return Ok(out);
    };
    let scale = to.width / from.width;
    // The inside in the light and colour of the lips around the opening.
    let Surround { colour: lips, grain } = surround(image, inner_lips);
    let deep = lips.map(|c| DEEP * c);
    let tongue = lips.map(|c| TONGUE * c);
    // The opening's tallest, for the oval the lips part in.
    let tallest = (0..=32)
        .map(|k| {
            let u = to.width * k as f32 / 32.0;
            to.lower_at(u) - to.upper_at(u)
        })
        .fold(0.0f32, f32::max);
    let soft = (0.15 * tallest).max(1.0);
    // The teeth's light: their own whites (the template's brightest tenth
    // inside its loop) towards the photo's, half way and by one gain for
    // all three channels, no colour cast (eye whites lie in the brows'
    // shade and take the sky's blue; teeth under the lip are neither as dim
    // nor as blue).
    let gain = match white {
        Some(w) => {
            let own = brightest_tenth(&template.image, &template.contour);
            (luma(w) / luma(own).max(1.0)).sqrt().clamp(0.7, 1.0)
        }
        None => 1.0,
    };

    let inside = polygon_mask(bw, bh, &local);
    let feather = (0.25 * mean_opening(inner_lips)).clamp(1.0, 6.0);
    out.data
        .par_chunks_mut(image.width)
        .skip(y0)
        .take(bh)
        .enumerate()
        .for_each(|(j, row)| {
            // Only the loop's edges within a feather width of this row can
            // make the blend partial; elsewhere inside it is 1.
            let y = j as f32 + 0.5;
            let near: Vec<[[f32; 2]; 2]> = (0..local.len())
                .map(|k| [local[k], local[(k + 1) % local.len()]])
                .filter(|[a, b]| a[1].min(b[1]) - feather <= y && y <= a[1].max(b[1]) + feather)
                .collect();
            for i in 0..bw {
                if !inside.get(i, j) {
                    continue;
                }
                let p = Vec2::new(i as f32 + 0.5, y);
                let [u, v] = to.local(p);
                // The inside: dark, the tongue showing towards the lower
                // lip's middle.
                let (up, low) = (to.upper_at(u), to.lower_at(u));
                let depth = ((v - up) / (low - up).max(1e-3)).clamp(0.0, 1.0);
                let side = (2.0 * u / to.width - 1.0).clamp(-1.0, 1.0);
                // Towards the corners the lips meet: the inside keeps to an
                // oval as tall as the opening (the loop of a jaw opened by
                // the rig is square at its ends), the lips' own pixels
                // beyond it.
                let half = 0.5 * tallest * (1.0 - side * side).max(0.0).sqrt();
                let oval = match half < 0.5 * (low - up) {
                    true => smoothstep(0.0, soft, half - (v - 0.5 * (up + low)).abs()),
                    false => 1.0,
                };
                let w_tongue = smoothstep(0.35, 1.0, depth) * (1.0 - side * side);
                let dark: [f32; 3] = std::array::from_fn(|k| deep[k] + w_tongue * (tongue[k] - deep[k]));
                // The teeth, below the upper lip in the template's pixels.
                let below = (v - up).max(0.0) / scale;
                let u = u / scale;
                let (top, height) = (from.upper_at(u), (from.lower_at(u) - from.upper_at(u)).max(1e-3));
                let teeth = 1.0 - smoothstep(0.7, 1.0, below / height);
                let src = if teeth > 0.0 {
                    let t = sample_bilinear(&template.image, from.point(u, top + below), Border::Replicate);
                    std::array::from_fn(|k| teeth * gain * t[k] + (1.0 - teeth) * dark[k])
                } else {
                    dark
                };
                let edge = distance_to_segments([p.x, p.y], near.iter().copied()) / feather;
                let alpha = smoothstep(0.0, 1.0, edge) * oval;
                // The photo's grain, which a template cut from another photo
                // and a painted inside lack.
                let noise = grain * unit_noise(x0 + i, y0 + j);
                let dst = &mut row[x0 + i];
                for k in 0..3 {
                    dst[k] += alpha * (src[k] + noise - dst[k]);
                }
            }
        });
    Ok(out)
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The two points of `contour: #N×2` farthest apart: the mouth's corners.
fn corners(contour: &[[f32; 2]]) -> (usize, usize) {
    let mut best = (0, 0, -1.0f32);
    for (a, p) in contour.iter().enumerate() {
        for (b, q) in contour.iter().enumerate().skip(a + 1) {
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if d > best.2 {
                best = (a, b, d);
            }
        }
    }
    (best.0, best.1)
}

/// An inner-lip loop in the mouth's own frame: `u` from one corner towards
/// the other, `v` across, down the face.
struct Lips {
    origin: Vec2,
    along: Vec2,
    across: Vec2,
    width: f32,
    /// `(u, v)` of the upper and the lower lip's points, corner to corner.
    upper: Vec<[f32; 2]>,
    lower: Vec<[f32; 2]>,
}

impl Lips {
    /// `points: #N×2` split at `corners` (indices into it); `None` if the
    /// corners coincide.
    fn new(points: &[[f32; 2]], corners: (usize, usize)) -> Option<Self> {
        let (mut a, mut b) = (Vec2::from(points[corners.0]), Vec2::from(points[corners.1]));
        if b.x < a.x {
            std::mem::swap(&mut a, &mut b);
        }
        let width = (b - a).length();
        if width < 1e-3 {
            return None;
        }
        let along = (b - a) / width;
        // Image y points down, so this is down the face for an upright one.
        let across = along.perp();
        let to_local = |p: &[f32; 2]| {
            let d = Vec2::from(*p) - a;
            [d.dot(along), d.dot(across)]
        };
        let n = points.len();
        let (i, j) = corners;
        let arc = |from: usize, to: usize| -> Vec<[f32; 2]> {
            let len = (to + n - from) % n;
            (0..=len).map(|k| to_local(&points[(from + k) % n])).collect()
        };
        let (first, second) = (arc(i, j), arc(j, i));
        let mean_v = |arc: &[[f32; 2]]| arc.iter().map(|p| p[1]).sum::<f32>() / arc.len() as f32;
        let (upper, lower) = if mean_v(&first) <= mean_v(&second) {
            (first, second)
        } else {
            (second, first)
        };
        Some(Self {
            origin: a,
            along,
            across,
            width,
            upper,
            lower,
        })
    }

    fn local(&self, p: Vec2) -> [f32; 2] {
        let d = p - self.origin;
        [d.dot(self.along), d.dot(self.across)]
    }

    fn point(&self, u: f32, v: f32) -> Vec2 {
        self.origin + u * self.along + v * self.across
    }

    /// The upper lip's `v` at `u` (the highest where it folds back).
    fn upper_at(&self, u: f32) -> f32 {
        arc_at(&self.upper, u, f32::min)
    }

    /// The lower lip's `v` at `u` (the lowest where it folds back).
    fn lower_at(&self, u: f32) -> f32 {
        arc_at(&self.lower, u, f32::max)
    }
}

/// `v` of the polyline `arc: #P×2` of `(u, v)` points where it crosses `u`
/// (`pick` between crossings; the nearest end's `v` beyond them).
fn arc_at(arc: &[[f32; 2]], u: f32, pick: fn(f32, f32) -> f32) -> f32 {
    let mut found: Option<f32> = None;
    for w in arc.windows(2) {
        let ([u0, v0], [u1, v1]) = (w[0], w[1]);
        if (u0 - u) * (u1 - u) <= 0.0 {
            let t = if u1 != u0 { (u - u0) / (u1 - u0) } else { 0.5 };
            let v = v0 + t * (v1 - v0);
            found = Some(found.map_or(v, |f| pick(f, v)));
        }
    }
    found.unwrap_or_else(|| {
        let (first, last) = (arc[0], arc[arc.len() - 1]);
        if (first[0] - u).abs() < (last[0] - u).abs() {
            first[1]
        } else {
            last[1]
        }
    })
}

/// The lips around a mouth's opening, as [`surround`] measures them.
struct Surround {
    /// Mean colour, 0–255.
    colour: [f32; 3],
    /// The standard deviation of the photo's fine grain there (luma,
    /// robust: the median deviation from each pixel's 3×3 mean).
    grain: f32,
}

/// `image` within [`LIP_RING_PX`] outside the loop `points: #N×2` (px).
fn surround(image: &Plane<[f32; 3]>, points: &[[f32; 2]]) -> Surround {
    let none = Surround {
        colour: [0.0; 3],
        grain: 0.0,
    };
    let (lo, hi) = bounds(points);
    let r = LIP_RING_PX;
    let Some(rect) = Rect::covering(
        [lo[0] - r, lo[1] - r],
        [hi[0] + r, hi[1] + r],
        image.width,
        image.height,
    ) else {
        return none;
    };
    let local: Vec<[f32; 2]> = points
        .iter()
        .map(|p| [p[0] - rect.x0 as f32, p[1] - rect.y0 as f32])
        .collect();
    let inside = polygon_mask(rect.x1 - rect.x0, rect.y1 - rect.y0, &local);
    let edges: Vec<[[f32; 2]; 2]> = (0..local.len())
        .map(|k| [local[k], local[(k + 1) % local.len()]])
        .collect();
    let luma_at = |x: usize, y: usize| luma(*image.get(x, y));
    let (mut sum, mut n, mut deviations) = ([0.0f64; 3], 0usize, Vec::new());
    for j in 0..rect.y1 - rect.y0 {
        // Only the edges within reach of this row can be near its pixels.
        let y = j as f32 + 0.5;
        let near: Vec<[[f32; 2]; 2]> = edges
            .iter()
            .filter(|[a, b]| a[1].min(b[1]) - r <= y && y <= a[1].max(b[1]) + r)
            .copied()
            .collect();
        for i in 0..rect.x1 - rect.x0 {
            let p = [i as f32 + 0.5, y];
            if *inside.get(i, j) || distance_to_segments(p, near.iter().copied()) > r {
                continue;
            }
            let (x, y) = (rect.x0 + i, rect.y0 + j);
            let c = image.get(x, y);
            for k in 0..3 {
                sum[k] += f64::from(c[k]);
            }
            n += 1;
            if x > 0 && y > 0 && x + 1 < image.width && y + 1 < image.height {
                let mean = (0..9).map(|m| luma_at(x + m % 3 - 1, y + m / 3 - 1)).sum::<f32>() / 9.0;
                deviations.push((luma_at(x, y) - mean).abs());
            }
        }
    }
    if n == 0 {
        return none;
    }
    let grain = if deviations.is_empty() {
        0.0
    } else {
        let mid = deviations.len() / 2;
        // 1.4826 × median |deviation| estimates a normal σ; a pixel less
        // its 3×3 mean keeps 8/9 of the noise's variance (σ × √(9/8)).
        1.4826 * (9.0f32 / 8.0).sqrt() * *deviations.select_nth_unstable_by(mid, f32::total_cmp).1
    };
    Surround {
        colour: sum.map(|s| (s / n as f64) as f32),
        grain,
    }
}

/// A fixed noise of mean 0 and standard deviation 1 at pixel `(x, y)`: a
/// sum of three uniform hashes of the pixel.
fn unit_noise(x: usize, y: usize) -> f32 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    let mut sum = 0.0f32;
    for _ in 0..3 {
        h ^= h >> 33;
        h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        h ^= h >> 29;
        sum += (h >> 40) as f32 / (1u64 << 24) as f32;
    }
    // Three uniforms on [0, 1): variance 1/4.
    2.0 * (sum - 1.5)
}

/// The eye whites of `image` inside the eye loops `eyes` (each `#N×2`, px):
/// the mean colour of each loop's brightest tenth, over the loops; `None`
/// where the eyes show too few pixels to tell (closed, or tiny).
pub fn eye_white(image: &Plane<[f32; 3]>, eyes: &[Vec<[f32; 2]>]) -> Option<[f32; 3]> {
    let whites: Vec<[f32; 3]> = eyes
        .iter()
        .filter(|e| e.len() >= 3)
        .filter_map(|e| {
            let (lo, hi) = bounds(e);
            let rect = Rect::covering(lo, hi, image.width, image.height)?;
            let local: Vec<[f32; 2]> = e
                .iter()
                .map(|p| [p[0] - rect.x0 as f32, p[1] - rect.y0 as f32])
                .collect();
            let crop = image.crop(rect);
            let white = brightest_tenth(&crop, &local);
            let pixels = polygon_mask(crop.width, crop.height, &local)
                .data
                .iter()
                .filter(|&&m| m)
                .count();
            (pixels >= MIN_EYE_PIXELS).then_some(white)
        })
        .collect();
    (!whites.is_empty()).then(|| [0, 1, 2].map(|k| whites.iter().map(|w| w[k]).sum::<f32>() / whites.len() as f32))
}

/// The mean colour of the brightest tenth (by luma) of `image`'s pixels
/// inside the loop `points: #N×2` (px); black if none.
fn brightest_tenth(image: &Plane<[f32; 3]>, points: &[[f32; 2]]) -> [f32; 3] {
    let inside = polygon_mask(image.width, image.height, points);
    let mut pixels: Vec<[f32; 3]> = image
        .data
        .iter()
        .zip(&inside.data)
        .filter(|(_, m)| **m)
        .map(|(p, _)| *p)
        .collect();
    if pixels.is_empty() {
        return [0.0; 3];
    }
    pixels.sort_by(|a, b| luma(*b).total_cmp(&luma(*a)));
    let top = &pixels[..pixels.len().div_ceil(10)];
    [0, 1, 2].map(|k| top.iter().map(|p| p[k]).sum::<f32>() / top.len() as f32)
}

/// How open the mouth bounded by `inner_lips: #N×2` is: its mean height
/// ([`mean_opening`]) over the distance between its corners.
pub fn opening_ratio(inner_lips: &[[f32; 2]]) -> f32 {
    if inner_lips.len() < 3 {
        return 0.0;
    }
    let (a, b) = corners(inner_lips);
    let width = (inner_lips[a][0] - inner_lips[b][0]).hypot(inner_lips[a][1] - inner_lips[b][1]);
    if width > 0.0 {
        mean_opening(inner_lips) / width
    } else {
        0.0
    }
}

/// The pixels of a `width × height` image that [`mouth_fill`] fills for
/// the opening `inner_lips: #P×2`: its box within the image, or `None` for
/// a closed mouth (mean height below [`MIN_OPENING_PX`], or not a number)
/// or one with no pixel centre of the image inside it (its box may still
/// reach into the image beside a corner).
pub(crate) fn opening_window(inner_lips: &[[f32; 2]], width: usize, height: usize) -> Option<Rect> {
    let opening = mean_opening(inner_lips);
    if opening.is_nan() || opening < MIN_OPENING_PX {
        return None;
    }
    let (lo, hi) = bounds(inner_lips);
    let window = Rect::covering(lo, hi, width, height)?;
    let local: Vec<[f32; 2]> = inner_lips
        .iter()
        .map(|p| [p[0] - window.x0 as f32, p[1] - window.y0 as f32])
        .collect();
    polygon_mask(window.width(), window.height(), &local)
        .data
        .contains(&true)
        .then_some(window)
}

/// Twice the area of the closed loop `points: #P×2` (an opening: the inner
/// lips, an eye) over its perimeter: for a thin opening, about 0.8 of its
/// height at the middle.
pub fn mean_opening(points: &[[f32; 2]]) -> f32 {
    let (mut area2, mut perimeter) = (0.0f32, 0.0f32);
    for (k, a) in points.iter().enumerate() {
        let b = points[(k + 1) % points.len()];
        area2 += a[0] * b[1] - b[0] * a[1];
        perimeter += (b[0] - a[0]).hypot(b[1] - a[1]);
    }
    if perimeter > 0.0 { area2.abs() / perimeter } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_opening_is_filled_only_where_the_image_has_pixels_inside_it() {
        // Open (20 px tall), off the image's top-left corner: its box
        // reaches 2 px into the image, the loop itself does not.
        let off = ellipse([-8.0, -8.0], 10.0, 10.0);
        assert!(opening_window(&off, 100, 80).is_none());
        // Moved 5 px in, the loop covers the corner's pixels.
        let corner = ellipse([-3.0, -3.0], 10.0, 10.0);
        let w = opening_window(&corner, 100, 80).unwrap();
        assert_eq!((w.x0, w.y0), (0, 0));
        assert!(opening_window(&ellipse([50.0, 40.0], 10.0, 10.0), 100, 80).is_some());
        // Closed: never.
        assert!(opening_window(&ellipse([50.0, 40.0], 10.0, 0.2), 100, 80).is_none());
    }

    /// A 24-point ellipse about `c` with semi-axes `a`, `b`.
    fn ellipse(c: [f32; 2], a: f32, b: f32) -> Vec<[f32; 2]> {
        (0..24)
            .map(|k| (k as f32 * std::f32::consts::TAU / 24.0).sin_cos())
            .map(|(s, co)| [c[0] + a * co, c[1] + b * s])
            .collect()
    }

    /// A 120×80 image of grey 100 with a red template of 40×30 whose
    /// contour is an ellipse about its centre.
    fn setup() -> (Plane<[f32; 3]>, MouthTemplate) {
        let image = Plane::filled(120, 80, [100.0; 3]);
        let mut t = Plane::filled(40, 30, [200.0, 20.0, 20.0]);
        // A vertical stripe of blue down the template's middle, to follow.
        for y in 0..30 {
            for x in 19..21 {
                t.data[y * 40 + x] = [0.0, 0.0, 250.0];
            }
        }
        let template = MouthTemplate {
            id: "t".into(),
            name: "test".into(),
            image: t,
            contour: ellipse([20.0, 15.0], 16.0, 10.0),
        };
        (image, template)
    }

    #[test]
    fn the_teeth_hang_from_the_upper_lip_at_the_templates_scale_and_the_inside_is_dark_below() {
        let (image, template) = setup();
        // Twice as wide as the template's opening and three times as tall.
        let lips = ellipse([60.0, 40.0], 32.0, 30.0);
        let out = mouth_fill(&image, &lips, &template, None).unwrap();
        let inside = polygon_mask(120, 80, &lips);
        for (k, (o, i)) in out.data.iter().zip(&image.data).enumerate() {
            if !inside.data[k] {
                assert_eq!(o, i, "pixel {k} outside the opening changed");
            }
        }
        // 10 px below the upper lip (y = 10): the template 5 px below its
        // own, its stripe where its middle lands.
        assert!((out.get(70, 20)[0] - 200.0).abs() < 2.0, "{:?}", out.get(70, 20));
        assert!(out.get(60, 20)[2] > 150.0, "{:?}", out.get(60, 20));
        // The template's opening (20 px, 40 here) ends 50 px below the
        // upper lip: dark there, darker than the lips (grey 100) around.
        for y in [55, 62] {
            let p = out.get(60, y);
            assert!(p.iter().all(|&c| c < 70.0), "({y}): {p:?}");
        }
        // Stretched to the opening, the template would be red down to the
        // lower lip.
        assert!(out.get(70, 50)[0] < 100.0, "{:?}", out.get(70, 50));
    }

    #[test]
    fn the_teeth_take_the_photos_light_from_its_eye_whites_but_never_brighter() {
        let (image, template) = setup();
        let lips = ellipse([60.0, 40.0], 32.0, 30.0);
        let red = |white| mouth_fill(&image, &lips, &template, white).unwrap().get(70, 20)[0];
        // The template's whites (its brightest tenth: its red, luma 73.8)
        // against eye whites of luma 37: half as bright, the teeth
        // √½ as bright.
        assert!(
            (red(Some([37.0; 3])) - 200.0 * 0.5f32.sqrt()).abs() < 2.0,
            "{}",
            red(Some([37.0; 3]))
        );
        assert_eq!(red(Some([200.0; 3])), red(None));
        // Eye whites read from the photo: each eye loop's brightest tenth.
        let mut photo = Plane::filled(100, 40, [60.0, 50.0, 40.0]);
        for (k, p) in photo.data.iter_mut().enumerate() {
            let (x, y) = ((k % 100) as f32, (k / 100) as f32);
            if (x - 20.0).abs() < 6.0 && (y - 20.0).abs() < 3.0 {
                *p = [210.0, 205.0, 200.0];
            }
        }
        let eye = ellipse([25.0, 20.0], 15.0, 6.0);
        let w = eye_white(&photo, &[eye]).unwrap();
        assert!((w[0] - 210.0).abs() < 1.0 && (w[2] - 200.0).abs() < 1.0, "{w:?}");
        assert_eq!(eye_white(&photo, &[ellipse([25.0, 20.0], 2.0, 1.0)]), None);
    }

    #[test]
    fn the_inside_has_the_photos_grain() {
        let (mut image, template) = setup();
        // The photo grey 100 with a grain of σ 6 (luma).
        for (k, p) in image.data.iter_mut().enumerate() {
            *p = [100.0 + 6.0 * unit_noise(k % 120 + 1000, k / 120); 3];
        }
        let out = mouth_fill(&image, &ellipse([60.0, 40.0], 32.0, 30.0), &template, None).unwrap();
        // Deep inside (dark, below the teeth): the spread about the local
        // mean, as the photo's.
        let deviations: Vec<f32> = (52..60)
            .flat_map(|y| (50..70).map(move |x| (x, y)))
            .map(|(x, y)| {
                let mean = (0..9).map(|m| out.get(x + m % 3 - 1, y + m / 3 - 1)[1]).sum::<f32>() / 9.0;
                out.get(x, y)[1] - mean
            })
            .collect();
        let sigma = (deviations.iter().map(|d| d * d).sum::<f32>() / deviations.len() as f32).sqrt() * 1.06;
        println!("the inside's grain σ {sigma:.2}");
        assert!((5.4..6.6).contains(&sigma), "grain {sigma}");
    }

    #[test]
    fn a_closed_or_off_image_mouth_is_left_alone_and_bad_input_is_an_error() {
        let (image, template) = setup();
        let closed = ellipse([60.0, 40.0], 32.0, 0.5);
        assert_eq!(mouth_fill(&image, &closed, &template, None).unwrap(), image);
        let off = ellipse([-100.0, 40.0], 32.0, 15.0);
        assert_eq!(mouth_fill(&image, &off, &template, None).unwrap(), image);
        let mut lips = ellipse([60.0, 40.0], 32.0, 15.0);
        assert_eq!(
            mouth_fill(&image, &lips[..20], &template, None).unwrap_err(),
            RefinementError::Length {
                what: "inner_lips",
                got: 20,
                expected: 24
            }
        );
        assert_eq!(
            mouth_fill(&image, &lips[..2], &template, None).unwrap_err(),
            RefinementError::TooFewPoints {
                what: "inner_lips",
                got: 2,
                min: 3
            }
        );
        lips[5][1] = f32::INFINITY;
        assert_eq!(
            mouth_fill(&image, &lips, &template, None).unwrap_err(),
            RefinementError::NonFinite {
                what: "inner_lips",
                k: 5
            }
        );
        assert!(matches!(
            MouthTemplate::from_png("x".into(), "x".into(), b"not a png", template.contour.clone()),
            Err(RefinementError::BadTemplate { .. })
        ));
    }

    #[test]
    fn a_cut_template_holds_its_contour_over_the_same_pixels() {
        let image = Plane::from_vec(
            120,
            80,
            (0..120 * 80)
                .map(|i| [(i % 120) as f32, (i / 120) as f32, 0.0])
                .collect(),
        );
        let lips = ellipse([60.0, 40.0], 20.0, 8.0);
        let t = MouthTemplate::cut("c".into(), "cut".into(), &image, &lips).unwrap();
        // Width 40 + 2·10 margin, height 16 + 2·10.
        assert_eq!((t.image.width, t.image.height), (60, 36));
        let [x, y] = t.contour[0];
        let p = t.image.get(x as usize, y as usize);
        assert_eq!([p[0], p[1]], [lips[0][0].floor(), lips[0][1].floor()]);
    }
}
