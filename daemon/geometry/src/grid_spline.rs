//! A field on a regular grid made smooth: its uniform cubic B-spline,
//! sampled on a grid `k` times finer.
//!
//! A piecewise-affine map over a coarse grid bends every straight line at
//! the cell edges where its gradient changes; on a warped photo a strong
//! edge (a jaw's outline, an ear's rim) shows those bends as steps. The
//! cubic B-spline of the same vertex values is C², and its sampling on a
//! finer grid bends lines only by the fine cells' small angles.

/// `#((nx−1)k+1)·((ny−1)k+1)×2`: the uniform cubic B-spline of
/// `vtx2val: #(nx·ny)×2` (values at an `nx × ny` grid's vertices, row by
/// row, zero on the grid's border) at the vertices of the grid with each
/// cell split into `k × k`, row by row.
///
/// Beyond the border the values are continued oddly (`val(−i) = −val(i)`),
/// so the spline is zero along the whole border, as the values are there.
/// The spline's finite differences along x (and along y) between the fine
/// vertices are convex combinations of the coarse ones along the same axis,
/// so any bound on those (a norm of the difference of neighbouring
/// displacements) holds for the fine grid too.
///
/// Panics if `vtx2val` does not have `nx·ny` rows, or `nx`, `ny` or `k` is 0.
pub fn grid_spline(nx: usize, ny: usize, vtx2val: &[[f64; 2]], k: usize) -> Vec<[f64; 2]> {
    assert!(nx > 0 && ny > 0 && k > 0, "an empty grid or subdivision");
    assert_eq!(vtx2val.len(), nx * ny, "vtx2val has the wrong number of rows");
    let (fx, fy) = ((nx - 1) * k + 1, (ny - 1) * k + 1);
    let weights = phase_weights(k);
    // Along x for every coarse row, then along y for every fine column.
    let mut rows = vec![[0.0; 2]; fx * ny];
    let mut line = Vec::with_capacity(nx + 3);
    for j in 0..ny {
        continued(&mut line, (0..nx).map(|i| vtx2val[j * nx + i]));
        spline_line(&line, &weights, |a, v| rows[j * fx + a] = v);
    }
    let mut out = vec![[0.0; 2]; fx * fy];
    for i in 0..fx {
        continued(&mut line, (0..ny).map(|j| rows[j * fx + i]));
        spline_line(&line, &weights, |b, v| out[b * fx + i] = v);
    }
    out
}

/// The cubic B-spline's four weights at each of the `k` phases `t = a/k`.
fn phase_weights(k: usize) -> Vec<[f64; 4]> {
    (0..k)
        .map(|a| {
            let t = a as f64 / k as f64;
            let s = 1.0 - t;
            let (t2, t3) = (t * t, t * t * t);
            [
                s * s * s / 6.0,
                (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
                (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
                t3 / 6.0,
            ]
        })
        .collect()
}

/// `line` set to `values` with the odd continuation the spline's support
/// reaches: one value before (`−values[1]`), one after (`−values[n−2]`),
/// and a last that only ever gets weight 0 (the last coarse value is
/// taken at phase 0); a single value is continued as itself.
fn continued(line: &mut Vec<[f64; 2]>, values: impl Iterator<Item = [f64; 2]>) {
    line.clear();
    line.push([0.0; 2]);
    line.extend(values);
    let n = line.len() - 1;
    let (before, after) = if n == 1 {
        (line[1], line[1])
    } else {
        (line[2].map(|c| -c), line[n - 1].map(|c| -c))
    };
    line[0] = before;
    line.push(after);
    line.push([0.0; 2]);
}

/// The spline of a [`continued`] line at every fine index `a` (coarse index
/// `a / k`, `k = weights.len()`), up to the last coarse value.
fn spline_line(line: &[[f64; 2]], weights: &[[f64; 4]], mut put: impl FnMut(usize, [f64; 2])) {
    let (k, n) = (weights.len(), line.len() - 3);
    for i in 0..n {
        let phases = if i + 1 == n { 1 } else { k };
        // Control values i−1 ..= i+2 are line[i] ..= line[i+3].
        let c = &line[i..i + 4];
        for (p, w) in weights[..phases].iter().enumerate() {
            let x = w[0] * c[0][0] + w[1] * c[1][0] + w[2] * c[2][0] + w[3] * c[3][0];
            let y = w[0] * c[0][1] + w[1] * c[1][1] + w[2] * c[2][1] + w[3] * c[3][1];
            put(i * k + p, [x, y]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(nx: usize, ny: usize, f: impl Fn(usize, usize) -> [f64; 2]) -> Vec<[f64; 2]> {
        (0..nx * ny).map(|v| f(v % nx, v / nx)).collect()
    }

    #[test]
    fn zero_on_the_border_and_a_constant_reproduced_inside() {
        // 1 inside, 0 on the border: the spline is 0 on the whole fine border.
        let (nx, ny, k) = (7, 6, 3);
        let v = field(nx, ny, |i, j| {
            if i == 0 || j == 0 || i == nx - 1 || j == ny - 1 {
                [0.0; 2]
            } else {
                [1.0, -2.0]
            }
        });
        let s = grid_spline(nx, ny, &v, k);
        let (fx, fy) = ((nx - 1) * k + 1, (ny - 1) * k + 1);
        assert_eq!(s.len(), fx * fy);
        for b in 0..fy {
            for a in 0..fx {
                if a == 0 || b == 0 || a == fx - 1 || b == fy - 1 {
                    assert!(
                        s[b * fx + a].iter().all(|c| c.abs() < 1e-12),
                        "{a},{b}: {:?}",
                        s[b * fx + a]
                    );
                }
            }
        }
        // Two cells in from the border the constant is reproduced (the
        // spline reproduces constants where its support sees only them).
        let centre = s[(3 * k) * fx + 3 * k];
        assert!(
            (centre[0] - 1.0).abs() < 1e-12 && (centre[1] + 2.0).abs() < 1e-12,
            "{centre:?}"
        );
    }

    #[test]
    fn linear_fields_are_reproduced_away_from_the_border() {
        let (nx, ny, k) = (9, 8, 4);
        let v = field(nx, ny, |i, j| [2.0 * i as f64 - j as f64, 0.5 * j as f64]);
        let s = grid_spline(nx, ny, &v, k);
        let fx = (nx - 1) * k + 1;
        for b in 2 * k..=(ny - 3) * k {
            for a in 2 * k..=(nx - 3) * k {
                let (x, y) = (a as f64 / k as f64, b as f64 / k as f64);
                let got = s[b * fx + a];
                assert!(
                    (got[0] - (2.0 * x - y)).abs() < 1e-9 && (got[1] - 0.5 * y).abs() < 1e-9,
                    "{a},{b}: {got:?}"
                );
            }
        }
    }

    #[test]
    fn neighbouring_differences_stay_within_the_coarse_ones() {
        // A field with a sharp bump: no fine difference along x (or y)
        // exceeds, scaled to a coarse step, the largest coarse one.
        let (nx, ny, k) = (10, 9, 4);
        let v = field(nx, ny, |i, j| {
            if (i, j) == (4, 4) {
                [3.0, -1.0]
            } else if (i, j) == (5, 4) {
                [-2.0, 2.0]
            } else {
                [0.0; 2]
            }
        });
        let s = grid_spline(nx, ny, &v, k);
        let fx = (nx - 1) * k + 1;
        let diff = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        let coarse = (0..nx * ny)
            .flat_map(|p| {
                let (i, j) = (p % nx, p / nx);
                [
                    (i + 1 < nx).then(|| diff(v[p], v[p + 1])),
                    (j + 1 < ny).then(|| diff(v[p], v[p + nx])),
                ]
            })
            .flatten()
            .fold(0.0, f64::max);
        let fine = (0..s.len())
            .flat_map(|p| {
                let a = p % fx;
                [
                    (a + 1 < fx).then(|| diff(s[p], s[p + 1])),
                    (p + fx < s.len()).then(|| diff(s[p], s[p + fx])),
                ]
            })
            .flatten()
            .fold(0.0, f64::max);
        assert!(
            fine * k as f64 <= coarse + 1e-9,
            "fine {fine} × {k} against coarse {coarse}"
        );
    }

    /// `tests/fixtures/grid_spline.json`: a field and its spline as this
    /// function computes them, which the tablet page's port (its `warp.ts`,
    /// drawing the preview's warp) is tested against. Rewritten with
    /// `CARIC_WRITE_FIXTURES=1`; otherwise it must be this spline's, byte
    /// for byte.
    #[test]
    fn the_tablet_page_s_fixture_is_this_spline() {
        let (nx, ny, k) = (6, 5, 3);
        let v = field(nx, ny, |i, j| {
            if i == 0 || j == 0 || i == nx - 1 || j == ny - 1 {
                [0.0; 2]
            } else {
                [
                    (i as f64 * 1.7).sin() * 5.0 + j as f64,
                    (j as f64 * 0.9).cos() * 3.0 - i as f64 * 0.25,
                ]
            }
        });
        let s = grid_spline(nx, ny, &v, k);
        let list = |vals: &[[f64; 2]]| {
            vals.iter()
                .flatten()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        let json = format!(
            "{{\"nx\":{nx},\"ny\":{ny},\"k\":{k},\"values\":[{}],\"spline\":[{}]}}\n",
            list(&v),
            list(&s)
        );
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/grid_spline.json");
        if std::env::var_os("CARIC_WRITE_FIXTURES").is_some() {
            std::fs::write(path, &json).unwrap();
        }
        let committed = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            committed == json,
            "{path} is not this spline's: rewrite it with CARIC_WRITE_FIXTURES=1 cargo test -p caric-geometry grid_spline"
        );
    }
}
