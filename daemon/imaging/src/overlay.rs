//! Drawing feature curves over a photo.

use glam::Vec2;
use image::RgbImage;

/// Draws the polyline `pts: #N×2` (photo pixels) with an anti-aliased round
/// pen of `width` pixels, closing it back to the first point if `closed`.
pub fn draw_polyline(img: &mut RgbImage, pts: &[[f32; 2]], closed: bool, width: f32, color: [u8; 3]) {
    let n = pts.len();
    let segments = if closed { n } else { n.saturating_sub(1) };
    for i in 0..segments {
        let (a, b) = (Vec2::from(pts[i]), Vec2::from(pts[(i + 1) % n]));
        draw_segment(img, a, b, width * 0.5, color);
    }
    if n == 1 {
        draw_segment(img, Vec2::from(pts[0]), Vec2::from(pts[0]), width * 0.5, color);
    }
}

/// A filled anti-aliased disc of `radius` pixels at `p`.
pub fn draw_dot(img: &mut RgbImage, p: [f32; 2], radius: f32, color: [u8; 3]) {
    draw_segment(img, Vec2::from(p), Vec2::from(p), radius, color);
}

/// A capsule of radius `r` around segment a–b, coverage from the distance to
/// the segment; each pixel is blended once per segment, so joints overlap
/// slightly but never leave gaps.
fn draw_segment(img: &mut RgbImage, a: Vec2, b: Vec2, r: f32, color: [u8; 3]) {
    if !(a.is_finite() && b.is_finite() && r.is_finite()) {
        return;
    }
    let (w, h) = (img.width() as i64, img.height() as i64);
    let lo = a.min(b) - Vec2::splat(r + 1.0);
    let hi = a.max(b) + Vec2::splat(r + 1.0);
    let (x0, y0) = ((lo.x.floor() as i64).max(0), (lo.y.floor() as i64).max(0));
    let (x1, y1) = ((hi.x.ceil() as i64).min(w - 1), (hi.y.ceil() as i64).min(h - 1));
    let ab = b - a;
    let len2 = ab.length_squared();
    for y in y0..=y1 {
        for x in x0..=x1 {
            let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let t = if len2 > 0.0 {
                ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (p - (a + ab * t)).length();
            let cover = (r + 0.5 - d).clamp(0.0, 1.0);
            if cover > 0.0 {
                let px = img.get_pixel_mut(x as u32, y as u32);
                for c in 0..3 {
                    px[c] = (f32::from(px[c]) * (1.0 - cover) + f32::from(color[c]) * cover).round() as u8;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_on_the_line_and_not_far_from_it() {
        let mut img = RgbImage::new(40, 40);
        draw_polyline(&mut img, &[[5.0, 20.0], [35.0, 20.0]], false, 3.0, [255, 0, 0]);
        assert_eq!(img.get_pixel(20, 19)[0], 255);
        assert_eq!(img.get_pixel(20, 25)[0], 0);
        assert_eq!(img.get_pixel(2, 20)[0], 0);
        // Out-of-image and non-finite points are ignored, not a panic.
        draw_polyline(
            &mut img,
            &[[-50.0, -50.0], [f32::NAN, 3.0], [1e9, 1e9]],
            true,
            2.0,
            [0, 255, 0],
        );
    }
}
