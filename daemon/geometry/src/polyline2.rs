//! 2D polylines and loops, `#P×2` points each (like del-msh's
//! `polyline2`/`polyloop2`): arc length, points along it, distances,
//! winding, bounds. The sketch engine and the mouth refinement share them.

/// `#P` cumulative arc lengths of a `#P×2` polyline, starting at 0.
pub fn cumulative_lengths(poly: &[[f32; 2]]) -> Vec<f32> {
    let mut cum = Vec::with_capacity(poly.len());
    let mut total = 0.0;
    cum.push(0.0);
    for w in poly.windows(2) {
        total += distance(w[0], w[1]);
        cum.push(total);
    }
    cum
}

pub fn polyline_length(poly: &[[f32; 2]]) -> f32 {
    poly.windows(2).map(|w| distance(w[0], w[1])).sum()
}

/// `#P` fractions of arc length in [0, 1], uniform when the polyline has no
/// length (coincident points).
pub fn arc_fractions(poly: &[[f32; 2]]) -> Vec<f32> {
    let cum = cumulative_lengths(poly);
    let total = cum[cum.len() - 1];
    let last = (poly.len().max(2) - 1) as f32;
    if total > 1e-6 {
        cum.iter().map(|&s| s / total).collect()
    } else {
        (0..poly.len()).map(|i| i as f32 / last).collect()
    }
}

/// The point at arc length `s` along `poly`, whose cumulative lengths are
/// `cum`; clamped to the ends, which come back exactly.
pub fn point_at(poly: &[[f32; 2]], cum: &[f32], s: f32) -> [f32; 2] {
    if poly.len() == 1 {
        return poly[0];
    }
    let k = cum.partition_point(|&c| c <= s).clamp(1, poly.len() - 1) - 1;
    let length = cum[k + 1] - cum[k];
    let t = if length > 0.0 { (s - cum[k]) / length } else { 0.0 };
    let (a, b) = (poly[k], poly[k + 1]);
    if t <= 0.0 {
        a
    } else if t >= 1.0 {
        b
    } else {
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    }
}

pub fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

pub fn lerp(a: [f32; 2], b: [f32; 2], t: f32) -> [f32; 2] {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// Where the point of segment `a`–`b` nearest `p` lies, in [0, 1].
pub fn segment_parameter(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let length2 = dx * dx + dy * dy;
    if length2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Distance from `p` to the segments of `poly` (closed: with the segment
/// from its last point back to its first).
pub fn distance_to_polyline(p: [f32; 2], poly: &[[f32; 2]], closed: bool) -> f32 {
    if poly.len() == 1 {
        return distance(p, poly[0]);
    }
    let closing = (closed && poly.len() > 2).then(|| [poly[poly.len() - 1], poly[0]]);
    distance_to_segments(p, poly.windows(2).map(|w| [w[0], w[1]]).chain(closing))
}

/// Distance from `p` to the nearest of `segments` (each `[a, b]`; infinite
/// if there are none). Squared distances, one root at the end: a mouth
/// blend runs it per pixel and edge.
pub fn distance_to_segments(p: [f32; 2], segments: impl IntoIterator<Item = [[f32; 2]; 2]>) -> f32 {
    segments
        .into_iter()
        .map(|[a, b]| {
            let t = segment_parameter(p, a, b);
            let (ex, ey) = (p[0] - a[0] - t * (b[0] - a[0]), p[1] - a[1] - t * (b[1] - a[1]));
            ex * ex + ey * ey
        })
        .fold(f32::INFINITY, f32::min)
        .sqrt()
}

/// Symmetric mean distance between a stroke and an old curve, both closed
/// when the curve is: how near the stroke is to the curve's old extent.
pub fn mean_curve_distance(stroke: &[[f32; 2]], old: &[[f32; 2]], closed: bool) -> f32 {
    let mean = |from: &[[f32; 2]], to: &[[f32; 2]]| {
        from.iter().map(|&p| distance_to_polyline(p, to, closed)).sum::<f32>() / from.len() as f32
    };
    0.5 * (mean(stroke, old) + mean(old, stroke))
}

/// Twice the signed area of a polygon (positive when counter-clockwise in a
/// y-up frame), taken about its first point to keep f32 rounding small.
pub fn signed_area(poly: &[[f32; 2]]) -> f32 {
    let Some(&o) = poly.first() else { return 0.0 };
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            (a[0] - o[0]) * (b[1] - o[1]) - (b[0] - o[0]) * (a[1] - o[1])
        })
        .sum()
}

/// `(min, max)` corners of the points' bounding box; `None` when empty.
pub fn bounding_box(points: &[[f32; 2]]) -> Option<([f32; 2], [f32; 2])> {
    let first = *points.first()?;
    Some(points.iter().fold((first, first), |(lo, hi), p| {
        ([lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])])
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: [[f32; 2]; 4] = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];

    #[test]
    fn lengths_fractions_and_points_along_a_polyline() {
        let cum = cumulative_lengths(&SQUARE);
        assert_eq!(cum, [0.0, 2.0, 4.0, 6.0]);
        assert_eq!(polyline_length(&SQUARE), 6.0);
        assert_eq!(arc_fractions(&SQUARE), [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]);
        assert_eq!(arc_fractions(&[[1.0, 1.0]; 3]), [0.0, 0.5, 1.0], "no length: uniform");
        assert_eq!(point_at(&SQUARE, &cum, 3.0), [2.0, 1.0]);
        assert_eq!(
            (point_at(&SQUARE, &cum, -1.0), point_at(&SQUARE, &cum, 9.0)),
            (SQUARE[0], SQUARE[3]),
            "clamped to the ends"
        );
    }

    #[test]
    fn distances_winding_and_bounds() {
        assert_eq!(distance_to_polyline([1.0, 1.5], &SQUARE, false), 0.5);
        assert_eq!(
            distance_to_polyline([-1.0, 1.0], &SQUARE, true),
            1.0,
            "the closing segment counts"
        );
        assert!((distance_to_polyline([-1.0, 1.0], &SQUARE, false) - 2f32.sqrt()).abs() < 1e-6);
        assert_eq!(distance_to_segments([0.0, 0.0], []), f32::INFINITY);
        assert_eq!(segment_parameter([5.0, 1.0], [0.0, 0.0], [2.0, 0.0]), 1.0);
        assert_eq!(signed_area(&SQUARE), 8.0);
        assert_eq!(bounding_box(&SQUARE), Some(([0.0, 0.0], [2.0, 2.0])));
        assert_eq!(bounding_box(&[]), None);
        assert_eq!(mean_curve_distance(&SQUARE, &SQUARE, true), 0.0);
    }
}
