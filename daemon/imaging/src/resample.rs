//! Bilinear and bicubic sampling of a plane, and resampling of an RGB image
//! under an affine map.

use glam::{Affine2, Vec2};
use image::RgbImage;

use crate::Plane;

/// What a sample outside the image reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Border<T = [f32; 3]> {
    /// A constant pixel value (a colour: 0..255 per channel).
    Constant(T),
    /// The nearest edge pixel.
    Replicate,
}

/// A pixel value that bilinear interpolation mixes: grey (`f32`) or colour
/// (`[f32; 3]`, per channel).
pub trait Texel: Copy {
    /// `self + (other − self)·t`.
    fn lerp(self, other: Self, t: f32) -> Self;
}

impl Texel for f32 {
    fn lerp(self, other: Self, t: f32) -> Self {
        self + (other - self) * t
    }
}

impl Texel for [f32; 3] {
    fn lerp(self, other: Self, t: f32) -> Self {
        std::array::from_fn(|k| self[k].lerp(other[k], t))
    }
}

/// The value of `img` (W×H) at continuous position `p` (pixel centres at
/// half-integers), interpolated bilinearly between the four nearest pixels.
pub fn sample_bilinear<T: Texel>(img: &Plane<T>, p: Vec2, border: Border<T>) -> T {
    bilinear(img.width, img.height, p, border, |i| img.data[i])
}

/// [`sample_bilinear`] of a `w×h` image whose pixel at row-major index `i` is `pixel(i)`.
fn bilinear<T: Texel>(w: usize, h: usize, p: Vec2, border: Border<T>, pixel: impl Fn(usize) -> T) -> T {
    let (w, h) = (w as i64, h as i64);
    let (x, y) = (p.x - 0.5, p.y - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let fetch = |xi: i64, yi: i64| -> T {
        let (xi, yi) = match border {
            Border::Replicate => (xi.clamp(0, w - 1), yi.clamp(0, h - 1)),
            Border::Constant(c) => {
                if xi < 0 || yi < 0 || xi >= w || yi >= h {
                    return c;
                }
                (xi, yi)
            }
        };
        pixel((yi * w + xi) as usize)
    };
    let (a, b, c, d) = (
        fetch(x0, y0),
        fetch(x0 + 1, y0),
        fetch(x0, y0 + 1),
        fetch(x0 + 1, y0 + 1),
    );
    a.lerp(b, fx).lerp(c.lerp(d, fx), fy)
}

/// The value of the colour plane `img` at continuous position `p` (pixel
/// centres at half-integers), by Catmull-Rom bicubic interpolation over the
/// 4×4 nearest pixels, edge pixels replicated. Where a picture is the photo
/// resampled at a sub-pixel offset (the caricature's render textured from
/// the photo, the warped photo), bilinear interpolation averages
/// neighbouring pixels and takes a quarter to a third of the face's fine
/// detail away; this kernel keeps most of it. It overshoots slightly at
/// hard edges; the result is clamped to a colour's range, 0..=255.
pub fn sample_bicubic(img: &Plane<[f32; 3]>, p: Vec2) -> [f32; 3] {
    bicubic(img, p).map(|c| c.clamp(0.0, 255.0))
}

fn bicubic(img: &Plane<[f32; 3]>, p: Vec2) -> [f32; 3] {
    let (x, y) = (p.x - 0.5, p.y - 0.5);
    if img.data.is_empty() {
        return [0.0; 3];
    }
    // Far off the image (or not a number: a nearly degenerate triangle's
    // map) the edge pixels are all there is; the tap indices below would
    // overflow.
    if !(x.abs() < 1e6 && y.abs() < 1e6) {
        return sample_bilinear(img, p, Border::Replicate);
    }
    let (fx, fy) = (x.floor(), y.floor());
    let (wx, wy) = (catmull_rom(x - fx), catmull_rom(y - fy));
    let (w, h) = (img.width as i64, img.height as i64);
    let (x0, y0) = (fx as i64 - 1, fy as i64 - 1);
    let mut out = [0.0f32; 3];
    if x0 >= 0 && y0 >= 0 && x0 + 3 < w && y0 + 3 < h {
        // All 16 taps inside (nearly every sample): no clamping.
        let first = y0 as usize * img.width + x0 as usize;
        for (j, &b) in wy.iter().enumerate() {
            let row = &img.data[first + j * img.width..][..4];
            for (px, &a) in row.iter().zip(&wx) {
                for k in 0..3 {
                    out[k] += a * b * px[k];
                }
            }
        }
        return out;
    }
    for (j, &b) in wy.iter().enumerate() {
        let yi = (y0 + j as i64).clamp(0, h - 1) as usize;
        for (i, &a) in wx.iter().enumerate() {
            let xi = (x0 + i as i64).clamp(0, w - 1) as usize;
            let px = img.data[yi * img.width + xi];
            for k in 0..3 {
                out[k] += a * b * px[k];
            }
        }
    }
    out
}

/// Catmull-Rom's weights of the taps at −1, 0, 1, 2 for a position `t ∈
/// [0, 1)` past tap 0 (they sum to 1; `t = 0` reads tap 0 alone).
fn catmull_rom(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// Resamples `img` into a `width×height` RGB raster, row-major and
/// interleaved (`#H×#W×3`, values 0..255), where output pixel centre `q` reads
/// the input at `dst_to_src(q)`.
pub fn warp_affine(img: &RgbImage, dst_to_src: Affine2, width: usize, height: usize, border: Border) -> Vec<f32> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let raw = img.as_raw();
    let step = dst_to_src.matrix2.x_axis;
    let mut out = Vec::with_capacity(width * height * 3);
    for j in 0..height {
        // Source position (in pixel-index units, centres at integers) of the
        // row's first output pixel, then one step per pixel.
        let row = dst_to_src.transform_point2(Vec2::new(0.5, j as f32 + 0.5)) - Vec2::splat(0.5);
        for i in 0..width {
            let p = row + step * i as f32;
            let (x0, y0) = (p.x.floor(), p.y.floor());
            // Fast path: all four taps inside the image (most of any crop).
            if x0 >= 0.0 && y0 >= 0.0 && (x0 as usize) + 1 < w && (y0 as usize) + 1 < h {
                let (fx, fy) = (p.x - x0, p.y - y0);
                let o = (y0 as usize * w + x0 as usize) * 3;
                let o2 = o + w * 3;
                for k in 0..3 {
                    let (a, b) = (f32::from(raw[o + k]), f32::from(raw[o + 3 + k]));
                    let (c, d) = (f32::from(raw[o2 + k]), f32::from(raw[o2 + 3 + k]));
                    let top = a + (b - a) * fx;
                    let bottom = c + (d - c) * fx;
                    out.push(top + (bottom - top) * fy);
                }
            } else {
                out.extend(bilinear(w, h, p + Vec2::splat(0.5), border, |i| {
                    std::array::from_fn(|k| f32::from(raw[3 * i + k]))
                }));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    fn ramp() -> RgbImage {
        RgbImage::from_fn(8, 6, |x, y| Rgb([(x * 10) as u8, (y * 20) as u8, 7]))
    }

    #[test]
    fn bicubic_reads_pixels_at_their_centres_and_keeps_detail_a_shift_averages() {
        // A stripe pattern of period 4 px (fine detail) with a ramp.
        let img = Plane {
            width: 16,
            height: 12,
            data: (0..16 * 12)
                .map(|i| {
                    let (x, y) = ((i % 16) as f32, (i / 16) as f32);
                    let v = 100.0 + 60.0 * (std::f32::consts::FRAC_PI_2 * x).sin() + 2.0 * y;
                    [v, 0.5 * v, 7.0]
                })
                .collect(),
        };
        for (x, y) in [(0, 0), (5, 4), (15, 11), (7, 0)] {
            let got = sample_bicubic(&img, Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let want = img.data[y * 16 + x];
            assert!((0..3).all(|k| (got[k] - want[k]).abs() < 1e-3), "{got:?} vs {want:?}");
        }
        // Overshoot at a black-to-white step stays in range.
        let step = Plane {
            width: 8,
            height: 4,
            data: (0..32).map(|i| if i % 8 < 4 { [0.0; 3] } else { [255.0; 3] }).collect(),
        };
        for k in 0..40 {
            let v = sample_bicubic(&step, Vec2::new(2.0 + 0.1 * k as f32, 2.0));
            assert!(v.iter().all(|c| (0.0..=255.0).contains(c)), "{v:?}");
        }
        // Positions no triangle's map should give do not panic: far off the
        // image the edge pixels, off to infinity nothing (NaN, as bilinear).
        let v = sample_bicubic(&step, Vec2::new(1e20, -1e20));
        assert!(v.iter().all(|c| (0.0..=255.0).contains(c)), "{v:?}");
        for p in [Vec2::new(f32::NEG_INFINITY, 2.0), Vec2::new(2.0, f32::INFINITY)] {
            let v = sample_bicubic(&step, p);
            assert!(
                v.iter().all(|c| c.is_nan() || (0.0..=255.0).contains(c)),
                "{v:?} at {p}"
            );
        }
        assert!(sample_bicubic(&step, Vec2::NAN).iter().all(|c| c.is_nan()));
        let empty = Plane::<[f32; 3]> {
            width: 0,
            height: 0,
            data: Vec::new(),
        };
        assert_eq!(sample_bicubic(&empty, Vec2::new(0.5, 0.5)), [0.0; 3]);
        // A uniform image stays uniform anywhere, off the image included.
        let flat = Plane {
            width: 5,
            height: 5,
            data: vec![[3.0, 4.0, 5.0]; 25],
        };
        for p in [Vec2::new(2.3, 1.7), Vec2::new(-3.0, 9.0), Vec2::new(0.1, 4.9)] {
            let got = sample_bicubic(&flat, p);
            assert!(
                (0..3).all(|k| (got[k] - flat.data[0][k]).abs() < 1e-4),
                "{got:?} at {p}"
            );
        }
        // Shifted a third of a pixel, the stripes keep more of their
        // amplitude than bilinear keeps (bilinear 0.75 of it, bicubic 0.91).
        let amplitude = |f: &dyn Fn(Vec2) -> [f32; 3]| {
            let row: Vec<f32> = (4..12)
                .map(|x| f(Vec2::new(x as f32 + 0.5 + 1.0 / 3.0, 6.5))[0])
                .collect();
            let mean = row.iter().sum::<f32>() / row.len() as f32;
            (row.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / row.len() as f32).sqrt()
        };
        let bicubic = amplitude(&|p| sample_bicubic(&img, p));
        let bilinear = amplitude(&|p| sample_bilinear(&img, p, Border::Replicate));
        let own = 60.0 / 2.0f32.sqrt();
        assert!(
            bicubic > 0.88 * own && bilinear < 0.8 * own,
            "bicubic {bicubic}, bilinear {bilinear}, own {own}"
        );
    }

    #[test]
    fn identity_warp_reproduces_the_image() {
        let img = ramp();
        let out = warp_affine(&img, Affine2::IDENTITY, 8, 6, Border::Replicate);
        let expect: Vec<f32> = img.as_raw().iter().map(|&v| f32::from(v)).collect();
        assert_eq!(out, expect);
    }

    #[test]
    fn halfway_between_pixels_is_the_mean_and_outside_reads_the_border() {
        let img = Plane::from_rgb(&ramp());
        let v = sample_bilinear(&img, Vec2::new(2.0, 0.5), Border::Replicate);
        assert_eq!(v, [15.0, 0.0, 7.0]);
        let v = sample_bilinear(&img, Vec2::new(-5.0, -5.0), Border::Constant([1.0, 2.0, 3.0]));
        assert_eq!(v, [1.0, 2.0, 3.0]);
        let v = sample_bilinear(&img, Vec2::new(100.0, 0.5), Border::Replicate);
        assert_eq!(v, [70.0, 0.0, 7.0]);
        // Grey planes sample the same way.
        let grey = img.map(|p| p[0] + p[1]);
        assert_eq!(
            sample_bilinear(&grey, Vec2::new(2.0, 1.0), Border::Replicate),
            15.0 + 10.0
        );
        assert_eq!(
            sample_bilinear(&grey, Vec2::new(-1.0, 0.5), Border::Constant(-4.0)),
            -4.0
        );
    }

    #[test]
    fn the_fast_path_agrees_with_per_pixel_sampling_under_rotation() {
        let img = RgbImage::from_fn(40, 30, |x, y| {
            Rgb([(x * 6) as u8, (y * 8) as u8, ((x * y) % 256) as u8])
        });
        let m = Affine2::from_scale_angle_translation(Vec2::new(1.3, 0.8), 0.6, Vec2::new(5.0, -8.0));
        let out = warp_affine(&img, m, 50, 45, Border::Constant([9.0, 9.0, 9.0]));
        let img = Plane::from_rgb(&img);
        for j in 0..45 {
            for i in 0..50 {
                let want = sample_bilinear(
                    &img,
                    m.transform_point2(Vec2::new(i as f32 + 0.5, j as f32 + 0.5)),
                    Border::Constant([9.0; 3]),
                );
                let got = &out[(j * 50 + i) * 3..(j * 50 + i) * 3 + 3];
                for k in 0..3 {
                    // Up to rounding of the source position on steep gradients.
                    assert!((got[k] - want[k]).abs() < 1e-2, "({i}, {j}): {got:?} vs {want:?}");
                }
            }
        }
    }

    #[test]
    fn a_scaled_warp_downsamples() {
        let img = ramp();
        // Output pixel centre q reads the input at 2q: a 4×3 image of every other 2×2 block's centre.
        let out = warp_affine(&img, Affine2::from_scale(Vec2::splat(2.0)), 4, 3, Border::Replicate);
        assert_eq!(&out[0..3], &[5.0, 10.0, 7.0]);
    }
}
