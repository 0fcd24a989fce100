//! Holes of a mask filled: every region outside it that does not reach the
//! plane's edge.

use crate::Plane;

/// `mask` with every 4-connected region of `false` pixels that does not
/// touch the plane's edge set to `true`.
///
/// The `false` pixels are taken as runs along rows, and runs of neighbouring
/// rows that share a column are joined (union–find): a region is a handful
/// of runs a row, so a face window of 3 MP is labelled in a few milliseconds
/// where a flood fill pixel by pixel took tens.
pub fn fill_holes(mask: &Plane<bool>) -> Plane<bool> {
    let (w, h) = mask.size();
    // Runs [row, first, end) of false pixels; each row's first run.
    let mut runs: Vec<[usize; 3]> = Vec::new();
    let mut row_start = Vec::with_capacity(h + 1);
    for (y, row) in mask.data.chunks(w.max(1)).enumerate().take(h) {
        row_start.push(runs.len());
        let mut x = 0;
        while x < w {
            if row[x] {
                x += 1;
                continue;
            }
            let first = x;
            while x < w && !row[x] {
                x += 1;
            }
            runs.push([y, first, x]);
        }
    }
    row_start.push(runs.len());
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    let find = |parent: &mut Vec<usize>, mut i: usize| {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    };
    for y in 1..h {
        let (mut a, mut b) = (row_start[y - 1], row_start[y]);
        while a < row_start[y] && b < row_start[y + 1] {
            let (ra, rb) = (runs[a], runs[b]);
            if ra[1] < rb[2] && rb[1] < ra[2] {
                let (pa, pb) = (find(&mut parent, a), find(&mut parent, b));
                parent[pa] = pb;
            }
            if ra[2] <= rb[2] {
                a += 1;
            } else {
                b += 1;
            }
        }
    }
    let mut outside = vec![false; runs.len()];
    for (i, r) in runs.iter().enumerate() {
        if r[0] == 0 || r[0] + 1 == h || r[1] == 0 || r[2] == w {
            let root = find(&mut parent, i);
            outside[root] = true;
        }
    }
    let mut filled = Plane::filled(w, h, true);
    for (i, &[y, first, end]) in runs.iter().enumerate() {
        if outside[find(&mut parent, i)] {
            filled.data[y * w + first..y * w + end].fill(false);
        }
    }
    filled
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
        assert_eq!(fill_holes(&Plane::filled(0, 0, false)), Plane::filled(0, 0, false));
    }

    /// Pixel-by-pixel flood fill from the edge: what `fill_holes` must equal.
    fn flood_filled(mask: &Plane<bool>) -> Plane<bool> {
        let (w, h) = mask.size();
        let mut outside = vec![false; w * h];
        let mut stack: Vec<usize> = (0..w * h)
            .filter(|&i| !mask.data[i] && (i % w == 0 || i % w == w - 1 || i / w == 0 || i / w == h - 1))
            .collect();
        stack.iter().for_each(|&i| outside[i] = true);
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

    #[test]
    fn random_masks_fill_as_a_flood_fill_does() {
        let mut rng = caric_testkit::noise::Lcg(7);
        for (w, h, density) in [(1, 9, 0.5), (9, 1, 0.5), (23, 17, 0.45), (40, 31, 0.55), (64, 64, 0.6)] {
            for _ in 0..20 {
                let data = (0..w * h).map(|_| rng.next_f32() < density).collect();
                let mask = Plane::from_vec(w, h, data);
                assert_eq!(fill_holes(&mask), flood_filled(&mask), "{w}×{h} at {density}");
            }
        }
    }
}
