//! Poisson image editing (Pérez et al. 2003): pasting the gradients of one
//! image into another with the other's values on the seam.

use crate::{Plane, Rect};

/// Finds f with Δf = Δsrc inside `mask` and f = dst elsewhere (Dirichlet
/// values from dst on the mask's outer boundary), per channel.
///
/// `dst`, `src`: `Plane<[f32; C]>` W×H; `mask`: `Plane<bool>` W×H (sizes must
/// agree: a mismatch is a programming error and panics). The Laplacian is the
/// 5-point one; a mask pixel on the image border drops its missing neighbour
/// from both Δf and Δsrc (a Neumann condition on f − src there). A connected
/// part of the mask that touches no pixel outside it (the whole image, say)
/// has no boundary values and keeps src.
///
/// Writing f = src + d, d is harmonic inside the mask with d = dst − src on
/// its boundary (the membrane of Farbman et al. 2009), solved over the mask's
/// bounding box: full multigrid for a start, then conjugate gradients
/// preconditioned by a V-cycle until no value changes by more than
/// [`TOLERANCE`] in an iteration. Everything outside the mask is copied from
/// `dst`.
pub fn poisson_blend<const C: usize>(
    dst: &Plane<[f32; C]>,
    src: &Plane<[f32; C]>,
    mask: &Plane<bool>,
) -> Plane<[f32; C]> {
    let (w, h) = dst.size();
    assert!(
        src.size() == (w, h) && mask.size() == (w, h),
        "poisson_blend: planes of different sizes"
    );
    let mut out = dst.clone();
    let Some(Rect { x0, y0, x1, y1 }) = Rect::bounding(mask) else {
        return out;
    };

    let mut levels = vec![Level::finest(dst, src, mask, (x0, y0, x1, y1))];
    while levels.last().is_some_and(|l| l.nx.max(l.ny) > COARSEST) {
        let coarse = levels.last().map(Level::coarsened).expect("non-empty");
        levels.push(coarse);
    }
    full_multigrid(&mut levels);
    let d = conjugate_gradient(&mut levels);

    let fine = &levels[0];
    for y in y0..y1 {
        for x in x0..x1 {
            let p = y * w + x;
            if mask.data[p] {
                let d = d[fine.index(x - x0, y - y0)];
                out.data[p] = std::array::from_fn(|k| src.data[p][k] + d[k]);
            }
        }
    }
    out
}

/// The iterations stop once none changes a value by more than this (grey
/// levels on a 0–255 scale). One shrinks the error about sevenfold, so the
/// error left is about a sixth of this, far below a photo's quantization.
pub const TOLERANCE: f32 = 0.05;

/// A bound that only non-finite input reaches.
const MAX_ITERATIONS: usize = 30;

/// Levels are coarsened until the longer side has at most this many cells.
const COARSEST: usize = 4;

/// Red-black Gauss–Seidel sweeps before and after each coarse correction.
const SWEEPS: usize = 2;

/// What a cell of a level is; coarse cells take the largest of their
/// children's, so the coarse domain covers the fine one.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// Outside the image: dropped from its neighbours' stencils.
    Absent,
    /// A known value, moved into the right-hand side: the unknown there is 0.
    Fixed,
    Unknown,
}

/// One grid of the hierarchy: `nx × ny` cells inside a ring of non-unknowns,
/// all arrays `(nx+2)×(ny+2)` row-major.
struct Level<const C: usize> {
    nx: usize,
    ny: usize,
    kind: Vec<Kind>,
    /// Number of present neighbours at an unknown, 0 elsewhere.
    diag: Vec<f32>,
    /// `1/diag` at an unknown, 0 elsewhere, so one sweep formula leaves every
    /// other cell at 0.
    inv_diag: Vec<f32>,
    /// The unknown (d on the finest level, a correction below it).
    u: Vec<[f32; C]>,
    /// Right-hand side of `diag·u_p − Σ u_q = b_p`, 0 off the unknowns.
    b: Vec<[f32; C]>,
    /// Residual scratch, 0 off the unknowns.
    r: Vec<[f32; C]>,
}

impl<const C: usize> Level<C> {
    fn stride(&self) -> usize {
        self.nx + 2
    }

    /// Padded index of interior cell (x, y).
    fn index(&self, x: usize, y: usize) -> usize {
        (y + 1) * self.stride() + x + 1
    }

    /// The mask's bounding box `[x0, x1)×[y0, y1)` of the image with a ring
    /// of one pixel, the boundary values d = dst − src moved into `b`.
    fn finest(
        dst: &Plane<[f32; C]>,
        src: &Plane<[f32; C]>,
        mask: &Plane<bool>,
        (x0, y0, x1, y1): (usize, usize, usize, usize),
    ) -> Self {
        let (nx, ny) = (x1 - x0, y1 - y0);
        // Image pixel of padded cell (i, j), if inside the image.
        let pixel = |i: usize, j: usize| {
            let (x, y) = ((x0 + i).checked_sub(1)?, (y0 + j).checked_sub(1)?);
            (x < dst.width && y < dst.height).then(|| y * dst.width + x)
        };
        let kind: Vec<Kind> = (0..(ny + 2) * (nx + 2))
            .map(|q| match pixel(q % (nx + 2), q / (nx + 2)) {
                None => Kind::Absent,
                Some(p) if mask.data[p] => Kind::Unknown,
                Some(_) => Kind::Fixed,
            })
            .collect();
        let mut level = Self::with_kinds(nx, ny, kind);
        let s = level.stride();
        for q in 0..level.b.len() {
            if level.kind[q] != Kind::Unknown {
                continue;
            }
            for n in [q - 1, q + 1, q - s, q + s] {
                if level.kind[n] == Kind::Fixed {
                    let p = pixel(n % s, n / s).expect("a fixed cell is in the image");
                    for k in 0..C {
                        level.b[q][k] += dst.data[p][k] - src.data[p][k];
                    }
                }
            }
        }
        level
    }

    /// A level of the given kinds with zero unknowns and right-hand side.
    fn with_kinds(nx: usize, ny: usize, kind: Vec<Kind>) -> Self {
        let s = nx + 2;
        let mut diag = vec![0.0; kind.len()];
        for y in 1..=ny {
            for x in 1..=nx {
                let q = y * s + x;
                if kind[q] == Kind::Unknown {
                    diag[q] = [q - 1, q + 1, q - s, q + s]
                        .iter()
                        .filter(|&&n| kind[n] != Kind::Absent)
                        .count() as f32;
                }
            }
        }
        let inv_diag = diag.iter().map(|&d| if d > 0.0 { 1.0 / d } else { 0.0 }).collect();
        let zeros = vec![[0.0; C]; kind.len()];
        Self {
            nx,
            ny,
            kind,
            diag,
            inv_diag,
            u: zeros.clone(),
            b: zeros.clone(),
            r: zeros,
        }
    }

    /// The next coarser level: cell (X, Y) over fine cells (2X..2X+1,
    /// 2Y..2Y+1), ring cells over the fine ring (clamped into it).
    fn coarsened(&self) -> Self {
        let (nx, ny) = (self.nx.div_ceil(2), self.ny.div_ceil(2));
        let fs = self.stride();
        let kind = (0..(ny + 2) * (nx + 2))
            .map(|q| {
                // Padded coarse (i, j) covers padded fine 2i−1 and 2i.
                let (i, j) = (q % (nx + 2), q / (nx + 2));
                let fx = |i: usize| [(2 * i).saturating_sub(1), 2 * i].map(|f| f.min(self.nx + 1));
                let fy = |j: usize| [(2 * j).saturating_sub(1), 2 * j].map(|f| f.min(self.ny + 1));
                let children = fy(j).map(|y| fx(i).map(|x| self.kind[y * fs + x]));
                let children = children.as_flattened();
                if children.iter().all(|&k| k == Kind::Unknown) {
                    Kind::Unknown
                } else if children.iter().any(|&k| k != Kind::Absent) {
                    Kind::Fixed
                } else {
                    Kind::Absent
                }
            })
            .collect();
        Self::with_kinds(nx, ny, kind)
    }

    /// Red-black Gauss–Seidel sweeps over the unknowns, red first, or black
    /// first when `reverse` (the adjoint order, which keeps the V-cycle a
    /// symmetric preconditioner).
    fn smooth(&mut self, sweeps: usize, reverse: bool) {
        let (s, nx) = (self.stride(), self.nx);
        for _ in 0..sweeps {
            for colour in [reverse as usize, !reverse as usize] {
                for y in 1..=self.ny {
                    let (above, rest) = self.u.split_at_mut(y * s);
                    let (row, below) = rest.split_at_mut(s);
                    let (up, down) = (&above[(y - 1) * s..], &below[..s]);
                    let (b, inv) = (&self.b[y * s..(y + 1) * s], &self.inv_diag[y * s..(y + 1) * s]);
                    for x in (1 + (y + colour) % 2..=nx).step_by(2) {
                        row[x] = std::array::from_fn(|k| {
                            (b[x][k] + row[x - 1][k] + row[x + 1][k] + up[x][k] + down[x][k]) * inv[x]
                        });
                    }
                }
            }
        }
    }

    /// `out = A v` at the unknowns (`out` is left alone elsewhere).
    fn apply(&self, v: &[[f32; C]], out: &mut [[f32; C]]) {
        let s = self.stride();
        for y in 1..=self.ny {
            for q in y * s + 1..=y * s + self.nx {
                if self.inv_diag[q] != 0.0 {
                    let d = self.diag[q];
                    out[q] =
                        std::array::from_fn(|k| d * v[q][k] - v[q - 1][k] - v[q + 1][k] - v[q - s][k] - v[q + s][k]);
                }
            }
        }
    }

    /// `r = b − A u` at the unknowns.
    fn residual(&mut self) {
        let mut r = std::mem::take(&mut self.r);
        self.apply(&self.u, &mut r);
        for (r, b) in r.iter_mut().zip(&self.b) {
            *r = std::array::from_fn(|k| b[k] - r[k]);
        }
        self.r = r;
    }
}

/// `coarse.b = Pᵀ values` (`values` on the fine level's layout, 0 off its
/// unknowns), the transpose of [`prolong_add`]'s P: per axis, weights ¼, ¾,
/// ¾, ¼ over the fine cells 2X−1 … 2X+2. The 5-point operator carries no
/// h², so a coarse cell's right-hand side is (2h)² times the mean of its
/// children's: these weights sum to 4.
fn restrict<const C: usize>(fine: &Level<C>, values: &[[f32; C]], coarse: &mut Level<C>) {
    const W: [f32; 4] = [0.25, 0.75, 0.75, 0.25];
    let fs = fine.stride();
    for y in 0..coarse.ny {
        for x in 0..coarse.nx {
            let c = coarse.index(x, y);
            let mut sum = [0.0; C];
            if coarse.inv_diag[c] != 0.0 {
                // Padded fine cells 2x … 2x+3 are interior 2x−1 … 2x+2; a
                // coarse unknown is at least one cell inside, so all exist.
                for (j, wy) in W.iter().enumerate() {
                    let row = &values[(2 * y + j) * fs + 2 * x..][..4];
                    for (v, wx) in row.iter().zip(W) {
                        for k in 0..C {
                            sum[k] += wx * wy * v[k];
                        }
                    }
                }
            }
            coarse.b[c] = sum;
        }
    }
}

/// `fine.u += P coarse.u`, P bilinear between cell centres (weights 9, 3, 3,
/// 1 over 16), at the fine unknowns.
fn prolong_add<const C: usize>(coarse: &Level<C>, fine: &mut Level<C>) {
    let cs = coarse.stride();
    for y in 0..fine.ny {
        let (cy, dy) = (y / 2 + 1, if y % 2 == 0 { -1isize } else { 1 });
        for x in 0..fine.nx {
            let f = fine.index(x, y);
            if fine.inv_diag[f] == 0.0 {
                continue;
            }
            let (cx, dx) = (x / 2 + 1, if x % 2 == 0 { -1isize } else { 1 });
            let (nx, ny) = (cx.wrapping_add_signed(dx), cy.wrapping_add_signed(dy));
            let at = |i: usize, j: usize| &coarse.u[j * cs + i];
            let (a, b, c, d) = (at(cx, cy), at(nx, cy), at(cx, ny), at(nx, ny));
            for k in 0..C {
                fine.u[f][k] += (9.0 * a[k] + 3.0 * (b[k] + c[k]) + d[k]) * (1.0 / 16.0);
            }
        }
    }
}

/// One V-cycle on `levels[0]` with the right-hand side it holds, from its
/// current `u`; from `u = 0` it is a symmetric approximate inverse of A.
fn v_cycle<const C: usize>(levels: &mut [Level<C>]) {
    let Some((fine, coarser)) = levels.split_first_mut() else {
        return;
    };
    let Some(coarse) = coarser.first_mut() else {
        // The coarsest grid has a few dozen cells: sweep it to convergence.
        fine.smooth(50, false);
        fine.smooth(50, true);
        return;
    };
    fine.smooth(SWEEPS, false);
    fine.residual();
    restrict(fine, &fine.r, coarse);
    coarse.u.fill([0.0; C]);
    v_cycle(coarser);
    prolong_add(&coarser[0], fine);
    fine.smooth(SWEEPS, true);
}

/// Full multigrid: the right-hand side restricted to every level, solved on
/// the coarsest, and each solution interpolated up as the next level's start
/// for one V-cycle.
fn full_multigrid<const C: usize>(levels: &mut [Level<C>]) {
    for l in 1..levels.len() {
        let (fine, coarse) = levels.split_at_mut(l);
        let fine = &fine[l - 1];
        restrict(fine, &fine.b, &mut coarse[0]);
    }
    for l in (0..levels.len()).rev() {
        if l + 1 < levels.len() {
            let (fine, coarse) = levels.split_at_mut(l + 1);
            prolong_add(&coarse[0], &mut fine[l]);
        }
        v_cycle(&mut levels[l..]);
    }
}

/// Conjugate gradients on `levels[0]`'s system from its `u`, each channel on
/// its own, preconditioned by a V-cycle: the solution, on that level's layout.
fn conjugate_gradient<const C: usize>(levels: &mut [Level<C>]) -> Vec<[f32; C]> {
    let dot = |a: &[[f32; C]], b: &[[f32; C]]| -> [f64; C] {
        let mut s = [0.0f64; C];
        for (a, b) in a.iter().zip(b) {
            for k in 0..C {
                s[k] += f64::from(a[k]) * f64::from(b[k]);
            }
        }
        s
    };
    let mut x = levels[0].u.clone();
    levels[0].residual();
    let mut r = levels[0].r.clone();
    let mut z = precondition(levels, &r);
    let mut rz = dot(&r, &z);
    let mut p = z.clone();
    let mut q = vec![[0.0; C]; x.len()];
    for _ in 0..MAX_ITERATIONS {
        levels[0].apply(&p, &mut q);
        let pq = dot(&p, &q);
        let alpha: [f32; C] = std::array::from_fn(|k| if pq[k] > 0.0 { (rz[k] / pq[k]) as f32 } else { 0.0 });
        let mut change = 0.0f32;
        for i in 0..x.len() {
            for k in 0..C {
                let step = alpha[k] * p[i][k];
                x[i][k] += step;
                r[i][k] -= alpha[k] * q[i][k];
                change = change.max(step.abs());
            }
        }
        if change.is_nan() || change < TOLERANCE {
            break;
        }
        z = precondition(levels, &r);
        let rz_next = dot(&r, &z);
        let beta: [f32; C] = std::array::from_fn(|k| if rz[k] > 0.0 { (rz_next[k] / rz[k]) as f32 } else { 0.0 });
        rz = rz_next;
        for (p, z) in p.iter_mut().zip(&z) {
            *p = std::array::from_fn(|k| z[k] + beta[k] * p[k]);
        }
    }
    x
}

/// One V-cycle from zero for right-hand side `r`: M⁻¹ r.
fn precondition<const C: usize>(levels: &mut [Level<C>], r: &[[f32; C]]) -> Vec<[f32; C]> {
    levels[0].b.copy_from_slice(r);
    levels[0].u.fill([0.0; C]);
    v_cycle(levels);
    levels[0].u.clone()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use caric_testkit::noise::unit_f32 as noise;

    pub(crate) fn ellipse(w: usize, h: usize, (cx, cy): (f32, f32), (rx, ry): (f32, f32)) -> Plane<bool> {
        let data = (0..w * h)
            .map(|p| {
                let (x, y) = ((p % w) as f32 + 0.5 - cx, (p / w) as f32 + 0.5 - cy);
                (x / rx).powi(2) + (y / ry).powi(2) <= 1.0
            })
            .collect();
        Plane::from_vec(w, h, data)
    }

    pub(crate) fn textured(w: usize, h: usize, seed: u64) -> Plane<[f32; 3]> {
        let mut rnd = noise(seed);
        let data = (0..w * h)
            .map(|p| {
                let (x, y) = ((p % w) as f32, (p / w) as f32);
                [
                    128.0 + 60.0 * (0.07 * x).sin() + 20.0 * rnd(),
                    90.0 + 0.3 * y + 30.0 * rnd(),
                    200.0 - 40.0 * (0.05 * (x + y)).cos(),
                ]
            })
            .collect();
        Plane::from_vec(w, h, data)
    }

    pub(crate) fn max_diff(a: &Plane<[f32; 3]>, b: &Plane<[f32; 3]>) -> f32 {
        a.data
            .iter()
            .zip(&b.data)
            .flat_map(|(p, q)| (0..3).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0, f32::max)
    }

    /// Largest |Δf − Δsrc| over the mask, with the 5-point Laplacian and
    /// neighbours outside the image dropped.
    fn max_residual(f: &Plane<[f32; 3]>, src: &Plane<[f32; 3]>, mask: &Plane<bool>) -> f32 {
        let (w, h) = (f.width, f.height);
        let mut worst = 0.0f32;
        for y in 0..h {
            for x in 0..w {
                if !mask.get(x, y) {
                    continue;
                }
                let nbrs = [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)];
                for k in 0..3 {
                    let lap = |img: &Plane<[f32; 3]>| {
                        nbrs.iter()
                            .filter(|&&(i, j)| i < w && j < h)
                            .map(|&(i, j)| img.get(i, j)[k] - img.get(x, y)[k])
                            .sum::<f32>()
                    };
                    worst = worst.max((lap(f) - lap(src)).abs());
                }
            }
        }
        worst
    }

    #[test]
    fn blending_an_image_into_itself_is_the_identity() {
        let img = textured(90, 70, 1);
        let mask = ellipse(90, 70, (40.0, 33.0), (30.0, 25.0));
        let f = poisson_blend(&img, &img, &mask);
        assert!(max_diff(&f, &img) < 1e-3);
        // Touching the image border (Neumann there) too.
        let border = ellipse(90, 70, (10.0, 60.0), (30.0, 25.0));
        assert!(max_diff(&poisson_blend(&img, &img, &border), &img) < 1e-3);
    }

    #[test]
    fn a_constant_offset_or_a_linear_ramp_in_src_is_removed() {
        // src = dst + c + ramp: f − src is harmonic with linear boundary
        // values −(c + ramp), so it is that linear function, and f = dst.
        let (w, h) = (120, 100);
        let dst = textured(w, h, 2);
        let mask = ellipse(w, h, (62.0, 48.0), (45.0, 38.0));
        let src = Plane::from_vec(
            w,
            h,
            dst.data
                .iter()
                .enumerate()
                .map(|(p, c)| {
                    let (x, y) = ((p % w) as f32, (p / w) as f32);
                    [c[0] + 40.0, c[1] - 25.0 + 0.8 * x, c[2] + 0.5 * x - 1.2 * y]
                })
                .collect(),
        );
        let f = poisson_blend(&dst, &src, &mask);
        assert!(max_diff(&f, &dst) < 2e-2, "{}", max_diff(&f, &dst));
    }

    #[test]
    fn a_linear_boundary_under_a_flat_src_is_interpolated_linearly() {
        let (w, h) = (150, 110);
        let ramp = |x: f32, y: f32| [20.0 + 0.9 * x, 200.0 - 1.1 * y, 100.0 + 0.4 * x + 0.6 * y];
        let dst = Plane::from_vec(w, h, (0..w * h).map(|p| ramp((p % w) as f32, (p / w) as f32)).collect());
        let src = Plane::filled(w, h, [128.0; 3]);
        // A non-convex domain: two overlapping ellipses.
        let (a, b) = (
            ellipse(w, h, (60.0, 50.0), (45.0, 30.0)),
            ellipse(w, h, (90.0, 62.0), (25.0, 40.0)),
        );
        let mask = Plane::from_vec(w, h, a.data.iter().zip(&b.data).map(|(&p, &q)| p || q).collect());
        let f = poisson_blend(&dst, &src, &mask);
        assert!(max_diff(&f, &dst) < 2e-2, "{}", max_diff(&f, &dst));
    }

    #[test]
    fn the_solution_satisfies_the_discrete_equation_on_a_random_mask() {
        let (w, h) = (160, 120);
        let (dst, src) = (textured(w, h, 3), textured(w, h, 4));
        // Blobs of random squares, some on the border, some one pixel wide.
        let mut rnd = noise(5);
        let mut mask = Plane::filled(w, h, false);
        for _ in 0..40 {
            let (x, y) = ((rnd() * w as f32) as usize, (rnd() * h as f32) as usize);
            let (sx, sy) = (1 + (rnd() * 30.0) as usize, 1 + (rnd() * 30.0) as usize);
            for j in y..(y + sy).min(h) {
                for i in x..(x + sx).min(w) {
                    mask.data[j * w + i] = true;
                }
            }
        }
        let f = poisson_blend(&dst, &src, &mask);
        assert_eq!((f.width, f.height), (w, h));
        assert!(f.data.iter().flatten().all(|v| v.is_finite()));
        let res = max_residual(&f, &src, &mask);
        assert!(res < 0.05, "residual {res}");
        for p in 0..w * h {
            if !mask.data[p] {
                assert_eq!(f.data[p], dst.data[p]);
            }
        }
    }

    #[test]
    fn an_empty_mask_copies_dst_and_a_full_mask_keeps_src() {
        let (dst, src) = (textured(20, 10, 6), textured(20, 10, 7));
        assert_eq!(poisson_blend(&dst, &src, &Plane::filled(20, 10, false)), dst);
        assert!(max_diff(&poisson_blend(&dst, &src, &Plane::filled(20, 10, true)), &src) < 1e-3);
    }
}
