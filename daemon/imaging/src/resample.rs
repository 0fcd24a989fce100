//! Bilinear sampling of a plane (grey or colour), and resampling of an RGB
//! image under an affine map.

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
