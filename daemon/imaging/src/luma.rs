//! A pixel's grey level.

/// Rec. 601 luma of an RGB pixel (any range; 0–255 in, 0–255 out): the Y of
/// JPEG's YCbCr, the grey level the stages compare brightness by.
pub fn luma(rgb: [f32; 3]) -> f32 {
    0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_is_its_own_luma_and_green_weighs_most() {
        assert!((luma([100.0; 3]) - 100.0).abs() < 1e-4);
        assert!(luma([0.0, 255.0, 0.0]) > luma([255.0, 0.0, 0.0]));
        assert!(luma([255.0, 0.0, 0.0]) > luma([0.0, 0.0, 255.0]));
    }
}
