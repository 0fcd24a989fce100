//! CIELAB (D65) for 0–255 sRGB pixels, through `palette`, and the one edit
//! reShading makes in it: a pixel's brightness changed, its hue and chroma
//! kept.

use palette::convert::FromColorUnclamped;
use palette::{FromColor, Lab, LinSrgb, Srgb};

/// `[L*, a*, b*]` of an sRGB pixel (0–255 per channel).
pub fn srgb_to_lab(rgb: [f32; 3]) -> [f32; 3] {
    let lab = Lab::from_color(Srgb::new(rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0).into_linear::<f32>());
    [lab.l, lab.a, lab.b]
}

/// The sRGB pixel (0–255) of `[L*, a*, b*]`, or `None` if it lies outside
/// the sRGB gamut.
pub fn lab_to_srgb(lab: [f32; 3]) -> Option<[f32; 3]> {
    let linear = LinSrgb::from_color_unclamped(Lab::new(lab[0], lab[1], lab[2]));
    let inside = [linear.red, linear.green, linear.blue]
        .iter()
        .all(|c| (-1e-4..=1.0 + 1e-4).contains(c));
    inside.then(|| {
        let rgb: Srgb<f32> = Srgb::from_linear(linear);
        [rgb.red, rgb.green, rgb.blue].map(|c| (c * 255.0).clamp(0.0, 255.0))
    })
}

/// `rgb` (0–255) with its luminance scaled by `gain` and its a*, b* kept:
/// L* is moved to that of the scaled luminance, or as far towards it as
/// the sRGB gamut allows (bisected), so that brightening a bright pixel or
/// darkening a dark one never shifts its hue by clipping a channel.
pub fn scale_luminance(rgb: [f32; 3], gain: f32) -> [f32; 3] {
    if gain == 1.0 {
        return rgb;
    }
    let [l, a, b] = srgb_to_lab(rgb);
    // L* of the luminance times `gain`: Y from L*, scaled, back.
    let y = if l > 8.0 {
        ((l + 16.0) / 116.0).powi(3)
    } else {
        l / 903.3
    };
    let y = (y * gain).clamp(0.0, 1.0);
    let target = if y > 0.008856 {
        116.0 * y.cbrt() - 16.0
    } else {
        903.3 * y
    };
    let at = |t: f32| lab_to_srgb([l + t * (target - l), a, b]);
    if let Some(full) = at(1.0) {
        return full;
    }
    // `rgb` itself is inside; bisect towards the edge.
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    for _ in 0..12 {
        let mid = 0.5 * (lo + hi);
        if at(mid).is_some() { lo = mid } else { hi = mid }
    }
    at(lo).unwrap_or(rgb)
}

/// `‖(a*, b*)₁ − (a*, b*)₂‖` of two sRGB pixels: how far apart their hue and
/// chroma are, whatever their brightness.
pub fn chroma_distance(p: [f32; 3], q: [f32; 3]) -> f32 {
    let ([_, a1, b1], [_, a2, b2]) = (srgb_to_lab(p), srgb_to_lab(q));
    (a1 - a2).hypot(b1 - b2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_colours_and_the_round_trip() {
        let white = srgb_to_lab([255.0; 3]);
        assert!(
            (white[0] - 100.0).abs() < 0.05 && white[1].abs() < 0.05 && white[2].abs() < 0.05,
            "{white:?}"
        );
        // sRGB red is L* 53.24, a* 80.09, b* 67.20.
        let red = srgb_to_lab([255.0, 0.0, 0.0]);
        assert!(
            (red[0] - 53.24).abs() < 0.1 && (red[1] - 80.09).abs() < 0.2 && (red[2] - 67.20).abs() < 0.2,
            "{red:?}"
        );
        for c in [[200.0, 150.0, 120.0], [10.0, 40.0, 30.0], [128.0, 128.0, 128.0]] {
            let back = lab_to_srgb(srgb_to_lab(c)).unwrap();
            assert!((0..3).all(|k| (back[k] - c[k]).abs() < 0.05), "{c:?} → {back:?}");
        }
    }

    #[test]
    fn scaling_luminance_keeps_chroma_even_at_the_gamut_edge() {
        let skin = [224.0, 172.0, 140.0];
        for gain in [0.5, 0.8, 1.3, 2.0, 3.0] {
            let out = scale_luminance(skin, gain);
            assert!(
                chroma_distance(skin, out) < 0.5,
                "gain {gain}: {out:?}, {:?} vs {:?}",
                srgb_to_lab(skin),
                srgb_to_lab(out)
            );
            let (l0, l1) = (srgb_to_lab(skin)[0], srgb_to_lab(out)[0]);
            assert!(
                if gain > 1.0 { l1 > l0 } else { l1 < l0 },
                "gain {gain}: L* {l0} → {l1}"
            );
        }
        // Away from the gamut's edge the luminance is scaled exactly:
        // Y ∝ ((L*+16)/116)³.
        let y = |rgb: [f32; 3]| ((srgb_to_lab(rgb)[0] + 16.0) / 116.0).powi(3);
        let mid = [120.0, 90.0, 70.0];
        assert!((y(scale_luminance(mid, 1.4)) / y(mid) - 1.4).abs() < 1e-3);
        assert_eq!(scale_luminance(mid, 1.0), mid);
    }
}
