//! The pixels inside a closed polygon: where the eyes and the open mouth of
//! the caricature lie, which the synthesis takes from the warped photo.

use crate::Plane;

/// `width × height`, true at pixel centres inside the closed polygon `pts:
/// #P×2` (pixels; even–odd rule, so a self-crossing outline still gives a
/// mask). Non-finite points make an empty mask.
pub fn polygon_mask(width: usize, height: usize, pts: &[[f32; 2]]) -> Plane<bool> {
    let mut mask = Plane::filled(width, height, false);
    if pts.len() < 3 || pts.iter().flatten().any(|c| !c.is_finite()) {
        return mask;
    }
    let (y0, y1) = pts.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| {
        (a.min(p[1]), b.max(p[1]))
    });
    let (first, last) = ((y0 - 0.5).ceil().max(0.0), (y1 - 0.5).floor().min(height as f32 - 1.0));
    if last < first {
        return mask;
    }
    let mut xs = Vec::new();
    for r in first as usize..=last as usize {
        let y = r as f32 + 0.5;
        crossings(pts, y, &mut xs);
        for span in xs.chunks_exact(2) {
            let c0 = (span[0] - 0.5).ceil().max(0.0) as usize;
            let c1 = (span[1] - 0.5).floor().min(width as f32 - 1.0);
            if c1 < c0 as f32 {
                continue;
            }
            for c in c0..=c1 as usize {
                mask.data[r * width + c] = true;
            }
        }
    }
    mask
}

/// Where the closed polygon `pts` crosses the line at height `y`, sorted
/// (into `xs`, cleared first): consecutive pairs are the spans inside it.
pub(crate) fn crossings(pts: &[[f32; 2]], y: f32, xs: &mut Vec<f32>) {
    xs.clear();
    for (k, a) in pts.iter().enumerate() {
        let b = pts[(k + 1) % pts.len()];
        // Half-open in y, so a vertex on the line counts once.
        if (a[1] <= y) != (b[1] <= y) {
            xs.push(a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
        }
    }
    xs.sort_by(f32::total_cmp);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_and_a_triangle_cover_their_pixel_centres() {
        let m = polygon_mask(10, 8, &[[2.0, 1.0], [7.0, 1.0], [7.0, 5.0], [2.0, 5.0]]);
        for y in 0..8 {
            for x in 0..10 {
                assert_eq!(*m.get(x, y), (2..7).contains(&x) && (1..5).contains(&y), "({x}, {y})");
            }
        }
        // Right triangle with legs 20: about half of 400 pixels.
        let t = polygon_mask(30, 30, &[[0.0, 0.0], [20.0, 0.0], [0.0, 20.0]]);
        let n = t.data.iter().filter(|&&b| b).count();
        assert!((190..=210).contains(&n), "{n}");
        assert!(*t.get(1, 1) && !t.get(15, 15));
    }

    #[test]
    fn off_image_and_degenerate_polygons_are_clipped_or_empty() {
        let m = polygon_mask(8, 8, &[[-10.0, -10.0], [30.0, -10.0], [30.0, 30.0], [-10.0, 30.0]]);
        assert!(m.data.iter().all(|&b| b));
        assert!(polygon_mask(8, 8, &[[1.0, 1.0], [5.0, 5.0]]).data.iter().all(|&b| !b));
        assert!(
            polygon_mask(8, 8, &[[1.0, 1.0], [f32::NAN, 5.0], [5.0, 1.0]])
                .data
                .iter()
                .all(|&b| !b)
        );
        assert!(
            polygon_mask(8, 8, &[[1.0, 20.0], [5.0, 30.0], [5.0, 20.0]])
                .data
                .iter()
                .all(|&b| !b)
        );
    }
}
