//! How much of each pixel a closed polygon covers: the anti-aliased
//! outline of an opening (an eye, the mouth) that the synthesis takes from
//! the warped photo.

use crate::Plane;
use crate::polygon_mask::crossings;

/// Sub-rows per pixel row: coverage is exact along x, sampled along y.
const SUB_ROWS: usize = 4;

/// `width × height`, the share in [0, 1] of each pixel inside the closed
/// polygon `pts: #P×2` (pixels; even–odd rule, as [`crate::polygon_mask`]):
/// exact along x, on [`SUB_ROWS`] lines per pixel along y. Non-finite points
/// cover nothing.
pub fn polygon_coverage(width: usize, height: usize, pts: &[[f32; 2]]) -> Plane<f32> {
    let mut cover = Plane::filled(width, height, 0.0f32);
    if pts.len() < 3 || pts.iter().flatten().any(|c| !c.is_finite()) {
        return cover;
    }
    let (y0, y1) = pts.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| {
        (a.min(p[1]), b.max(p[1]))
    });
    let rows = (y0.floor().max(0.0) as usize)..(y1.ceil().clamp(0.0, height as f32) as usize);
    let share = 1.0 / SUB_ROWS as f32;
    let mut xs = Vec::new();
    for r in rows {
        let row = &mut cover.data[r * width..(r + 1) * width];
        for s in 0..SUB_ROWS {
            crossings(pts, r as f32 + (s as f32 + 0.5) * share, &mut xs);
            for span in xs.chunks_exact(2) {
                let (a, b) = (span[0].max(0.0), span[1].min(width as f32));
                if b <= a {
                    continue;
                }
                // Each pixel column gets the length of the span inside it.
                for (c, px) in row
                    .iter_mut()
                    .enumerate()
                    .take(b.ceil() as usize)
                    .skip(a.floor() as usize)
                {
                    let inside = b.min(c as f32 + 1.0) - a.max(c as f32);
                    *px += share * inside.max(0.0);
                }
            }
        }
    }
    for c in &mut cover.data {
        *c = c.min(1.0);
    }
    cover
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_off_the_grid_covers_its_area_and_its_edge_pixels_in_part() {
        // 4.5 × 3.25 px from (2.25, 1.5): area 14.625.
        let sq = [[2.25, 1.5], [6.75, 1.5], [6.75, 4.75], [2.25, 4.75]];
        let c = polygon_coverage(10, 8, &sq);
        let area: f32 = c.data.iter().sum();
        assert!((area - 14.625).abs() < 1e-4, "{area}");
        assert!((c.get(2, 2) - 0.75).abs() < 1e-5, "left column {}", c.get(2, 2));
        assert!((c.get(4, 1) - 0.5).abs() < 1e-5, "top row {}", c.get(4, 1));
        assert!((c.get(6, 4) - 0.75 * 0.75).abs() < 1e-5, "corner {}", c.get(6, 4));
        assert_eq!(*c.get(4, 3), 1.0);
        assert_eq!(*c.get(8, 3), 0.0);
    }

    #[test]
    fn a_slanted_edge_covers_each_pixel_by_its_share_and_agrees_with_the_mask() {
        // Everything left of x = 3 + 0.4 y.
        let poly = [[-5.0, -1.0], [3.0 - 0.4, -1.0], [3.0 + 0.4 * 21.0, 21.0], [-5.0, 21.0]];
        let c = polygon_coverage(20, 20, &poly);
        let m = crate::polygon_mask(20, 20, &poly);
        for y in 0..20 {
            for x in 0..20 {
                // The exact share of the pixel left of the line.
                let exact = (0..1000)
                    .map(|i| {
                        let yy = y as f32 + (i as f32 + 0.5) / 1000.0;
                        (3.0 + 0.4 * yy - x as f32).clamp(0.0, 1.0)
                    })
                    .sum::<f32>()
                    / 1000.0;
                let got = *c.get(x, y);
                assert!((got - exact).abs() < 0.02, "({x}, {y}): {got} vs {exact}");
                if (got - 0.5).abs() > 0.1 {
                    assert_eq!(*m.get(x, y), got > 0.5, "({x}, {y}): {got}");
                }
            }
        }
    }

    #[test]
    fn off_image_and_degenerate_polygons_are_clipped_or_empty() {
        let all = polygon_coverage(8, 8, &[[-10.0, -10.0], [30.0, -10.0], [30.0, 30.0], [-10.0, 30.0]]);
        assert!(all.data.iter().all(|&c| c == 1.0));
        for pts in [
            vec![[1.0, 1.0], [5.0, 5.0]],
            vec![[1.0, 1.0], [f32::NAN, 5.0], [5.0, 1.0]],
            vec![[1.0, 20.0], [5.0, 30.0], [5.0, 20.0]],
        ] {
            assert!(polygon_coverage(8, 8, &pts).data.iter().all(|&c| c == 0.0), "{pts:?}");
        }
    }
}
