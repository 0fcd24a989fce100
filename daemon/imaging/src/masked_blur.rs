//! A Gaussian blur that stays inside a mask (normalized convolution).

use crate::Plane;

/// `plane` (`W×H`) blurred by a Gaussian of standard deviation `sigma`
/// pixels over the pixels of `mask` (`W×H`) alone: each pixel of `mask`
/// becomes the Gaussian-weighted mean of the mask's pixels around it, so
/// nothing outside the mask bleeds in; pixels outside `mask` are kept.
/// Separable, truncated at 3σ; `sigma ≤ 0` returns `plane` unchanged.
///
/// # Panics
/// If `mask` is not the size of `plane` (a caller's bug).
pub fn masked_blur(plane: &Plane<f32>, mask: &Plane<bool>, sigma: f32) -> Plane<f32> {
    assert_eq!(plane.size(), mask.size(), "masked_blur: mask and plane differ in size");
    if sigma <= 0.0 || !sigma.is_finite() {
        return plane.clone();
    }
    let (w, h) = plane.size();
    let radius = (3.0 * sigma).ceil() as usize;
    let kernel: Vec<f32> = (0..=radius)
        .map(|d| (-0.5 * (d as f32 / sigma).powi(2)).exp())
        .collect();
    // Weighted values and weights, blurred together along one axis.
    let pass = |src: &[[f32; 2]], step: usize, len: usize, lines: usize, stride: usize| -> Vec<[f32; 2]> {
        let mut out = vec![[0.0f32; 2]; src.len()];
        for line in 0..lines {
            let at = |i: usize| line * stride + i * step;
            for i in 0..len {
                let (lo, hi) = (i.saturating_sub(radius), (i + radius).min(len - 1));
                let mut acc = [0.0f32; 2];
                for j in lo..=hi {
                    let k = kernel[i.abs_diff(j)];
                    let [v, m] = src[at(j)];
                    acc[0] += k * v;
                    acc[1] += k * m;
                }
                out[at(i)] = acc;
            }
        }
        out
    };
    let weighted: Vec<[f32; 2]> = plane
        .data
        .iter()
        .zip(&mask.data)
        .map(|(&v, &m)| if m { [v, 1.0] } else { [0.0, 0.0] })
        .collect();
    let rows = pass(&weighted, 1, w, h, w);
    let both = pass(&rows, w, h, w, 1);
    let data = both
        .iter()
        .zip(&mask.data)
        .zip(&plane.data)
        .map(|((&[v, m], &inside), &keep)| if inside && m > 0.0 { v / m } else { keep })
        .collect();
    Plane::from_vec(w, h, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_stays_and_the_outside_does_not_bleed_in() {
        let (w, h) = (40, 30);
        // 1 inside a rectangle, 9 outside it: the blur keeps the inside 1.
        let mask = Plane::from_vec(w, h, (0..w * h).map(|p| (10..30).contains(&(p % w))).collect());
        let plane = Plane::from_vec(w, h, mask.data.iter().map(|&m| if m { 1.0 } else { 9.0 }).collect());
        let out = masked_blur(&plane, &mask, 3.0);
        for (p, (&o, &m)) in out.data.iter().zip(&mask.data).enumerate() {
            let want = if m { 1.0 } else { 9.0 };
            assert!((o - want).abs() < 1e-5, "pixel {p}: {o}");
        }
    }

    #[test]
    fn a_thin_line_spreads_into_a_gaussian_of_the_same_mass() {
        let (w, h) = (61, 5);
        let mask = Plane::filled(w, h, true);
        let mut plane = Plane::filled(w, h, 0.0f32);
        for y in 0..h {
            plane.data[y * w + 30] = 1.0;
        }
        let sigma = 4.0;
        let out = masked_blur(&plane, &mask, sigma);
        let row = &out.data[2 * w..3 * w];
        let peak = 1.0 / (sigma * (2.0 * std::f32::consts::PI).sqrt());
        assert!((row[30] - peak).abs() < 0.01 * peak, "{} against {peak}", row[30]);
        let mass: f32 = row.iter().sum();
        assert!((mass - 1.0).abs() < 0.01, "{mass}");
        // Unchanged with no blur.
        assert_eq!(masked_blur(&plane, &mask, 0.0), plane);
    }
}
