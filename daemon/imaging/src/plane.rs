//! `Plane<T>`: a row-major image of `width × height` pixels of any type —
//! `[f32; 3]` for colour (0–255, linear in the file's values), `f32` for grey
//! or α, `bool` for masks. The synthesis stages pass these between them.

use image::RgbImage;

#[derive(Debug, Clone, PartialEq)]
pub struct Plane<T> {
    pub width: usize,
    pub height: usize,
    /// `#width·height`, row-major: pixel (x, y) at `y * width + x`.
    pub data: Vec<T>,
}

impl<T: Clone> Plane<T> {
    /// A plane of `width × height` copies of `value`.
    pub fn filled(width: usize, height: usize, value: T) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }
}

/// A pixel rectangle `x0..x1 × y0..y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

impl Rect {
    /// The smallest rectangle holding every pixel of `mask` (W×H), or `None`
    /// for an empty mask.
    pub fn bounding(mask: &Plane<bool>) -> Option<Self> {
        let mut bb: Option<Rect> = None;
        for (y, row) in mask.data.chunks(mask.width).enumerate() {
            let (Some(a), Some(b)) = (row.iter().position(|&m| m), row.iter().rposition(|&m| m)) else {
                continue;
            };
            bb = Some(match bb {
                None => Rect {
                    x0: a,
                    y0: y,
                    x1: b + 1,
                    y1: y + 1,
                },
                Some(r) => Rect {
                    x0: r.x0.min(a),
                    y0: r.y0,
                    x1: r.x1.max(b + 1),
                    y1: y + 1,
                },
            });
        }
        bb
    }

    /// The pixels that `[lo, hi]` (continuous coordinates) touches, clipped
    /// to `width × height`; `None` when nothing is left.
    pub fn covering(lo: [f32; 2], hi: [f32; 2], width: usize, height: usize) -> Option<Self> {
        let clip = |v: f32, n: usize| if v.is_nan() { 0 } else { (v.max(0.0) as usize).min(n) };
        let (x0, y0) = (clip(lo[0].floor(), width), clip(lo[1].floor(), height));
        let (x1, y1) = (clip(hi[0].ceil(), width), clip(hi[1].ceil(), height));
        (x0 < x1 && y0 < y1).then_some(Self { x0, y0, x1, y1 })
    }

    /// The box of the finite `points` (pixels), grown on every side by
    /// `fraction` of its longer side plus `pad` pixels, clipped like
    /// [`Rect::covering`]; `None` without a finite point or when nothing is
    /// left.
    pub fn around(
        points: impl IntoIterator<Item = [f32; 2]>,
        fraction: f32,
        pad: f32,
        width: usize,
        height: usize,
    ) -> Option<Self> {
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in points.into_iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if lo[0] > hi[0] {
            return None;
        }
        let grow = fraction * (hi[0] - lo[0]).max(hi[1] - lo[1]) + pad;
        Self::covering(
            [lo[0] - grow, lo[1] - grow],
            [hi[0] + grow, hi[1] + grow],
            width,
            height,
        )
    }

    pub fn width(&self) -> usize {
        self.x1 - self.x0
    }

    pub fn height(&self) -> usize {
        self.y1 - self.y0
    }
}

impl<T: Copy> Plane<T> {
    /// The pixels of `rect` (which must lie inside the plane).
    pub fn crop(&self, rect: Rect) -> Plane<T> {
        let data = (rect.y0..rect.y1)
            .flat_map(|y| {
                self.data[y * self.width + rect.x0..y * self.width + rect.x1]
                    .iter()
                    .copied()
            })
            .collect();
        Plane::from_vec(rect.width(), rect.height(), data)
    }

    /// Writes `part` over the pixels of `rect` (its size).
    pub fn paste(&mut self, rect: Rect, part: &Plane<T>) {
        assert_eq!(
            part.size(),
            (rect.width(), rect.height()),
            "pasting a plane of the wrong size"
        );
        for (k, y) in (rect.y0..rect.y1).enumerate() {
            self.data[y * self.width + rect.x0..y * self.width + rect.x1]
                .copy_from_slice(&part.data[k * part.width..(k + 1) * part.width]);
        }
    }
}

impl<T> Plane<T> {
    /// A plane from `data: #width·height` (panics on a length mismatch: a
    /// programming error, never input).
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Self {
        assert_eq!(data.len(), width * height, "plane data of the wrong length");
        Self { width, height, data }
    }

    /// `(width, height)`: what planes passed together are checked to share.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    pub fn index(&self, x: usize, y: usize) -> usize {
        y * self.width + x
    }

    pub fn get(&self, x: usize, y: usize) -> &T {
        &self.data[y * self.width + x]
    }

    pub fn map<U>(&self, f: impl Fn(&T) -> U) -> Plane<U> {
        Plane {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(f).collect(),
        }
    }
}

impl Plane<[f32; 3]> {
    pub fn from_rgb(img: &RgbImage) -> Self {
        let data = img.pixels().map(|p| p.0.map(f32::from)).collect();
        Self {
            width: img.width() as usize,
            height: img.height() as usize,
            data,
        }
    }

    /// Rounded and clamped to 0–255 (a NaN becomes 0).
    pub fn to_rgb(&self) -> RgbImage {
        let mut out = RgbImage::new(self.width as u32, self.height as u32);
        for (o, p) in out.pixels_mut().zip(&self.data) {
            o.0 = p.map(|c| c.round().clamp(0.0, 255.0) as u8);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_round_trips_and_clamps() {
        let mut img = RgbImage::new(3, 2);
        img.put_pixel(2, 1, image::Rgb([1, 128, 255]));
        let p = Plane::from_rgb(&img);
        assert_eq!(*p.get(2, 1), [1.0, 128.0, 255.0]);
        assert_eq!(p.to_rgb(), img);
        let q = Plane::from_vec(1, 1, vec![[-3.0, 300.0, f32::NAN]]);
        assert_eq!(q.to_rgb().get_pixel(0, 0).0, [0, 255, 0]);
    }

    #[test]
    fn crop_and_paste_are_inverse_and_rects_clip() {
        let p = Plane::from_vec(4, 3, (0..12).collect::<Vec<i32>>());
        let r = Rect::covering([0.5, 0.2], [2.5, 1.9], 4, 3).unwrap();
        assert_eq!(
            r,
            Rect {
                x0: 0,
                y0: 0,
                x1: 3,
                y1: 2
            }
        );
        let c = p.crop(r);
        assert_eq!(c.data, vec![0, 1, 2, 4, 5, 6]);
        let mut q = Plane::filled(4, 3, -1);
        q.paste(r, &c);
        assert_eq!(q.data, vec![0, 1, 2, -1, 4, 5, 6, -1, -1, -1, -1, -1]);
        assert_eq!(
            Rect::covering([-5.0, -5.0], [100.0, 1.0], 4, 3),
            Some(Rect {
                x0: 0,
                y0: 0,
                x1: 4,
                y1: 1
            })
        );
        assert_eq!(Rect::covering([5.0, 0.0], [9.0, 1.0], 4, 3), None);
        // A 10×4 box grown by half its longer side and 1 px: 6 px a side.
        let r = Rect::around([[20.0, 20.0], [30.0, 24.0], [f32::NAN, 0.0]], 0.5, 1.0, 100, 100);
        assert_eq!(
            r,
            Some(Rect {
                x0: 14,
                y0: 14,
                x1: 36,
                y1: 30
            })
        );
        assert_eq!(Rect::around([[f32::NAN, 1.0]], 0.5, 1.0, 100, 100), None);
    }
}
