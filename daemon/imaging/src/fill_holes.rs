//! Holes of a mask filled: every region outside it that does not reach the
//! plane's edge.

use crate::Plane;

/// `mask` with every 4-connected region of `false` pixels that does not
/// touch the plane's edge set to `true`.
pub fn fill_holes(mask: &Plane<bool>) -> Plane<bool> {
    let (w, h) = mask.size();
    // Outside: reached from the edge through false pixels.
    let mut outside = vec![false; w * h];
    let mut stack: Vec<usize> = (0..w * h)
        .filter(|&i| !mask.data[i] && (i % w == 0 || i % w == w - 1 || i / w == 0 || i / w == h - 1))
        .collect();
    for &i in &stack {
        outside[i] = true;
    }
    while let Some(i) = stack.pop() {
        let (x, y) = (i % w, i / w);
        let next = [
            (x > 0).then(|| i - 1),
            (x + 1 < w).then(|| i + 1),
            (y > 0).then(|| i - w),
            (y + 1 < h).then(|| i + w),
        ];
        for j in next.into_iter().flatten() {
            if !mask.data[j] && !outside[j] {
                outside[j] = true;
                stack.push(j);
            }
        }
    }
    Plane::from_vec(w, h, outside.iter().map(|&o| !o).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ring_is_filled_and_a_notch_is_not() {
        // A 9×7 ring (its hole at (4, 3)), and a notch open to the edge.
        let rows = [
            "#########",
            "#.......#",
            "#.#####.#",
            "#.#...#.#",
            "#.#####.#",
            "#.......#",
            "####.####",
        ];
        let mask = Plane::from_vec(9, 7, rows.iter().flat_map(|r| r.chars().map(|c| c == '#')).collect());
        let filled = fill_holes(&mask);
        assert!(filled.get(4, 3), "the enclosed hole is filled");
        // The corridor inside the outer ring reaches the edge through the
        // notch at the bottom, so it stays.
        assert!(!filled.get(1, 1) && !filled.get(4, 6));
        assert!(
            mask.data.iter().zip(&filled.data).all(|(&m, &f)| !m || f),
            "nothing of the mask is lost"
        );
        assert_eq!(fill_holes(&Plane::filled(3, 3, false)), Plane::filled(3, 3, false));
    }
}
