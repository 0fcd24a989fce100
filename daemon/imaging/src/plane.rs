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
        Self { width, height, data: vec![value; width * height] }
    }
}

impl<T> Plane<T> {
    /// A plane from `data: #width·height` (panics on a length mismatch: a
    /// programming error, never input).
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Self {
        assert_eq!(data.len(), width * height, "plane data of the wrong length");
        Self { width, height, data }
    }

    pub fn index(&self, x: usize, y: usize) -> usize {
        y * self.width + x
    }

    pub fn get(&self, x: usize, y: usize) -> &T {
        &self.data[y * self.width + x]
    }

    pub fn map<U>(&self, f: impl Fn(&T) -> U) -> Plane<U> {
        Plane { width: self.width, height: self.height, data: self.data.iter().map(f).collect() }
    }
}

impl Plane<[f32; 3]> {
    pub fn from_rgb(img: &RgbImage) -> Self {
        let data = img.pixels().map(|p| p.0.map(f32::from)).collect();
        Self { width: img.width() as usize, height: img.height() as usize, data }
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
}
