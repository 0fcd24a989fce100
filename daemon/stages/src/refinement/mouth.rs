//! Mouth region filling (§6.2): a closed mouth that the sketch opens has no
//! content inside; a template, cut from a real photo of an open mouth, is
//! warped into the opening and composited with a feathered edge.
//!
//! The warp is mesh-based: a regular triangulation of the opening's
//! bounding box, each vertex mapped into the template by mean value
//! coordinates over the two inner-lip loops (Hormann and Floater 2006, valid
//! for any simple polygon), which take the target loop's k-th point onto the
//! template contour's k-th and interpolate smoothly between; the rasterizer
//! then resamples the template through the triangles.

use caric_geometry::grid_tri2vtx;
use caric_imaging::{PhotoLimits, Plane, Rect, decode_photo, polygon_mask};
use rayon::prelude::*;
use serde::Deserialize;

use super::{RefinementError, bounds, check_points};
use crate::render::render;
use caric_geometry::polyline2::distance_to_segments;

/// An opening whose mean height (twice its area over its perimeter) is
/// below this, px, counts as a closed mouth: [`mouth_fill`] leaves it alone.
pub const MIN_OPENING_PX: f32 = 2.0;

/// Side of the warp grid's cells, px: the mean-value map is smooth, and a
/// 4 px cell keeps its linear interpolation well under a pixel off.
const CELL: f32 = 4.0;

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

/// `image` (W×H, 0–255) with `template` warped into the mouth opening
/// bounded by `inner_lips: #N×2` (px; M_c's inner-lip loop projected into
/// the image, `LipsInner` order, `N` the template contour's length), the
/// template's contour point k landing on `inner_lips[k]`. The blend rises
/// from 0 on the loop to 1 a feather width inside it (a quarter of the
/// opening's mean height, 1–6 px), so pixels outside the loop are left
/// exactly as they were. An opening whose mean height is below
/// [`MIN_OPENING_PX`] (a closed mouth) gives back `image` unchanged, as does
/// one wholly outside the image.
pub fn mouth_fill(
    image: &Plane<[f32; 3]>,
    inner_lips: &[[f32; 2]],
    template: &MouthTemplate,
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
    let opening = mean_opening(inner_lips);
    let (lo, hi) = bounds(inner_lips);
    let Some(Rect { x0, y0, x1, y1 }) =
        Rect::covering(lo, hi, image.width, image.height).filter(|_| opening >= MIN_OPENING_PX)
    else {
        return Ok(out);
    };
    let (bw, bh) = (x1 - x0, y1 - y0);
    let local: Vec<[f32; 2]> = inner_lips
        .iter()
        .map(|p| [p[0] - x0 as f32, p[1] - y0 as f32])
        .collect();

    let nx = (bw as f32 / CELL).ceil() as usize + 1;
    let ny = (bh as f32 / CELL).ceil() as usize + 1;
    let (hx, hy) = (bw as f32 / (nx - 1) as f32, bh as f32 / (ny - 1) as f32);
    let vtx2xyz: Vec<[f32; 3]> = (0..nx * ny)
        .map(|v| [(v % nx) as f32 * hx, (v / nx) as f32 * hy, 0.0])
        .collect();
    let vtx2uv: Vec<[f32; 2]> = vtx2xyz
        .par_iter()
        .map(|p| mean_value_map(&local, &template.contour, [p[0], p[1]]))
        .collect();
    let warped = render(&template.image, &vtx2uv, &vtx2xyz, &grid_tri2vtx(nx, ny), bw, bh).color;

    let inside = polygon_mask(bw, bh, &local);
    let feather = (0.25 * opening).clamp(1.0, 6.0);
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
                let t = (distance_to_segments([i as f32 + 0.5, y], near.iter().copied()) / feather).min(1.0);
                let alpha = t * t * (3.0 - 2.0 * t);
                let (dst, src) = (&mut row[x0 + i], warped.get(i, j));
                for k in 0..3 {
                    dst[k] += alpha * (src[k] - dst[k]);
                }
            }
        });
    Ok(out)
}

/// Twice the area of the closed loop `points: #P×2` over its perimeter: for
/// a thin opening, about 0.8 of its height at the middle.
fn mean_opening(points: &[[f32; 2]]) -> f32 {
    let (mut area2, mut perimeter) = (0.0f32, 0.0f32);
    for (k, a) in points.iter().enumerate() {
        let b = points[(k + 1) % points.len()];
        area2 += a[0] * b[1] - b[0] * a[1];
        perimeter += (b[0] - a[0]).hypot(b[1] - a[1]);
    }
    if perimeter > 0.0 { area2.abs() / perimeter } else { 0.0 }
}

/// `Σ_k λ_k(x)·values[k]`, with `λ(x)` the mean value coordinates of `x`
/// in the closed loop `polygon: #N×2` (`values: #N×2`): exact at the
/// loop's points, linear along its edges, smooth elsewhere (also outside).
fn mean_value_map(polygon: &[[f32; 2]], values: &[[f32; 2]], x: [f32; 2]) -> [f32; 2] {
    let n = polygon.len();
    let s: Vec<[f64; 2]> = polygon
        .iter()
        .map(|p| [f64::from(p[0] - x[0]), f64::from(p[1] - x[1])])
        .collect();
    let r: Vec<f64> = s.iter().map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt()).collect();
    let lerp = |a: [f32; 2], b: [f32; 2], t: f64| [0, 1].map(|d| a[d] + (t as f32) * (b[d] - a[d]));
    // tan(α_k/2), α_k the signed angle at x from s_k to s_{k+1}, by
    // whichever of the two half-angle formulas is stable.
    let mut tan_half = vec![0.0f64; n];
    for k in 0..n {
        let l = (k + 1) % n;
        if r[k] < 1e-9 {
            return values[k];
        }
        let cross = s[k][0] * s[l][1] - s[k][1] * s[l][0];
        let dot = s[k][0] * s[l][0] + s[k][1] * s[l][1];
        let rr = r[k] * r[l];
        if dot < 0.0 && cross.abs() <= 1e-9 * rr {
            return lerp(values[k], values[l], r[k] / (r[k] + r[l]));
        }
        tan_half[k] = if dot >= 0.0 {
            cross / (rr + dot)
        } else {
            (rr - dot) / cross
        };
    }
    let (mut sum, mut acc) = (0.0f64, [0.0f64; 2]);
    for k in 0..n {
        let w = (tan_half[(k + n - 1) % n] + tan_half[k]) / r[k];
        sum += w;
        acc = [0, 1].map(|d| acc[d] + w * f64::from(values[k][d]));
    }
    acc.map(|a| (a / sum) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 24-point ellipse about `c` with semi-axes `a`, `b`.
    fn ellipse(c: [f32; 2], a: f32, b: f32) -> Vec<[f32; 2]> {
        (0..24)
            .map(|k| (k as f32 * std::f32::consts::TAU / 24.0).sin_cos())
            .map(|(s, co)| [c[0] + a * co, c[1] + b * s])
            .collect()
    }

    #[test]
    fn the_mean_value_map_is_exact_at_the_points_and_reproduces_affine_maps() {
        // A non-convex loop (an ellipse with a dent) mapped by an affine map:
        // mean value coordinates reproduce linear functions, inside and out.
        let mut poly = ellipse([50.0, 40.0], 30.0, 12.0);
        poly[6][1] = 36.0;
        let f = |p: [f32; 2]| [2.0 * p[0] - 0.5 * p[1] + 3.0, 0.25 * p[0] + 1.5 * p[1] - 7.0];
        let values: Vec<[f32; 2]> = poly.iter().map(|&p| f(p)).collect();
        for &x in &[
            [50.0, 40.0],
            [30.0, 45.0],
            [60.0, 30.5],
            [95.0, 40.0],
            [poly[3][0], poly[3][1]],
        ] {
            let (got, want) = (mean_value_map(&poly, &values, x), f(x));
            assert!(
                (got[0] - want[0]).abs() < 1e-3 && (got[1] - want[1]).abs() < 1e-3,
                "{x:?}: {got:?} vs {want:?}"
            );
        }
        // On an edge: the linear interpolation of its ends.
        let mid = [0.5 * (poly[0][0] + poly[1][0]), 0.5 * (poly[0][1] + poly[1][1])];
        let got = mean_value_map(&poly, &values, mid);
        let want = [0, 1].map(|d| 0.5 * (values[0][d] + values[1][d]));
        assert!((got[0] - want[0]).abs() < 1e-3 && (got[1] - want[1]).abs() < 1e-3);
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
    fn the_fill_warps_the_template_into_the_opening_and_leaves_the_outside() {
        let (image, template) = setup();
        // Twice as wide, 1.5 times as tall, elsewhere.
        let lips = ellipse([60.0, 40.0], 32.0, 15.0);
        let out = mouth_fill(&image, &lips, &template).unwrap();
        let inside = polygon_mask(120, 80, &lips);
        for (k, (o, i)) in out.data.iter().zip(&image.data).enumerate() {
            if !inside.data[k] {
                assert_eq!(o, i, "pixel {k} outside the opening changed");
            }
        }
        // Well inside: the template's red, the stripe where its middle lands.
        assert!((out.get(45, 40)[0] - 200.0).abs() < 1.0, "{:?}", out.get(45, 40));
        assert!(
            out.get(60, 40)[2] > 150.0 && out.get(64, 40)[2] < 30.0,
            "{:?}",
            out.get(60, 40)
        );
        // Near the loop, the blend is partial.
        let edge = out.get(50, 27)[0];
        assert!(edge > 100.0 && edge < 199.0, "{edge}");
    }

    #[test]
    fn a_closed_or_off_image_mouth_is_left_alone_and_bad_input_is_an_error() {
        let (image, template) = setup();
        let closed = ellipse([60.0, 40.0], 32.0, 0.5);
        assert_eq!(mouth_fill(&image, &closed, &template).unwrap(), image);
        let off = ellipse([-100.0, 40.0], 32.0, 15.0);
        assert_eq!(mouth_fill(&image, &off, &template).unwrap(), image);
        let mut lips = ellipse([60.0, 40.0], 32.0, 15.0);
        assert_eq!(
            mouth_fill(&image, &lips[..20], &template).unwrap_err(),
            RefinementError::Length {
                what: "inner_lips",
                got: 20,
                expected: 24
            }
        );
        assert_eq!(
            mouth_fill(&image, &lips[..2], &template).unwrap_err(),
            RefinementError::TooFewPoints {
                what: "inner_lips",
                got: 2,
                min: 3
            }
        );
        lips[5][1] = f32::INFINITY;
        assert_eq!(
            mouth_fill(&image, &lips, &template).unwrap_err(),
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
