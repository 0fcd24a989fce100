//! reShading (§6.1): the photo's lighting, estimated as second-order
//! spherical harmonics on the nose and cheeks, relights the fused image for
//! the exaggerated normals: `I_c = α · I^c_c` with `α = L(n_c)/L(n)`, held
//! at 1 on the face's boundary by a Poisson solve ("boundary control"),
//! all solved downsampled and upsampled bilinearly, α blurred at a fixed
//! share of the face's size first (no shading detail finer than the mesh). α changes brightness
//! only: it is applied to CIELAB's L*, a* and b* kept.

use caric_imaging::lab::scale_luminance;
use caric_imaging::sh_lighting::{ShFitError, ShFitParams, ShLight, fit_sh_lighting, sh_basis};
use caric_imaging::{Border, Plane, Rect, luma, masked_blur, sample_bilinear};
use glam::Vec2;
use rayon::prelude::*;

use caric_imaging::poisson::poisson_blend;

/// The display gamma relating a grey level to luminance.
const GAMMA: f32 = 2.2;

/// How reShading downsamples and limits α.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReShadingParams {
    /// The face's longer side, in pixels, at which the lighting and α are
    /// solved: the downsampling factor is `k = max(1, round(side / solve_side))`.
    pub solve_side: usize,
    /// `[min, max]` of α, before and after boundary control: a normal that
    /// the lighting barely reaches would otherwise make the ratio blow up.
    pub alpha_range: [f32; 2],
    /// The standard deviation of the blur α is given before boundary
    /// control, as a fraction of the face's longer side: the mesh's
    /// normals crease where a drawn outline pulled it (a grown nose's
    /// side), and their ratio drew those creases as lines a few pixels
    /// wide, darker or lighter than the skin around.
    pub smooth: f32,
    /// The lighting fit, in pixels of the downsampled image.
    pub fit: ShFitParams,
}

impl Default for ReShadingParams {
    fn default() -> Self {
        Self {
            solve_side: 256,
            alpha_range: [0.5, 2.0],
            smooth: 0.01,
            fit: ShFitParams::default(),
        }
    }
}

/// What reShading returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Reshaded {
    /// `I_c`: `W×H`, 0–255.
    pub image: Plane<[f32; 3]>,
    /// `W×H`: 1 outside the face and on its boundary.
    pub alpha: Plane<f32>,
    /// The photo's lighting, `L_0` fixed by the fit's prior.
    pub light: ShLight,
    /// The downsampling factor k the lighting and α were solved at.
    pub factor: usize,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReShadingError {
    #[error("{what} is {got:?} pixels, but the image is {expected:?}")]
    SizeMismatch {
        what: &'static str,
        got: (usize, usize),
        expected: (usize, usize),
    },
    #[error("the face mask is empty")]
    EmptyFace,
    #[error("estimating the lighting: {0}")]
    Fit(#[from] ShFitError),
}

/// Relights `image` (`I^c_c`, `W×H`, 0–255) for the exaggerated normals.
///
/// * `photo`: the original photo (`W×H`), whose grey values (BT.601 luma)
///   with the normals `n` of the fitted mesh M give the lighting;
/// * `region`: `W×H`, nose and cheek pixels, the fit's samples (only those
///   inside `face` are used);
/// * `n`, `n_c`: `W×H` unit normals of M and of M_c at each pixel, in the
///   photo's frame (x right, y down, z into the photo: a camera-facing
///   surface has n = (0, 0, −1)); read only inside `face`;
/// * `face`: `W×H`, where both normals exist.
///
/// Downsampled by k (the face's longer side / [`ReShadingParams::solve_side`]),
/// a low-resolution pixel is in the face (region) when its whole k×k block
/// is, and takes the normalized mean normals of its block. There
/// `α = max(L(n_c), ε) / max(L(n), ε)`, ε = 5 % of the mean shading over
/// the sphere, clamped to [`ReShadingParams::alpha_range`]; elsewhere α = 1;
/// then blurred over the face ([`ReShadingParams::smooth`], [`masked_blur`]).
/// Boundary control: `poisson_blend(1, α, face eroded by one pixel, 8-connected)`,
/// so α keeps its Laplacian inside and is exactly 1 beyond, then clamped
/// again. Upsampled bilinearly, α is exactly 1 on every full-resolution pixel
/// of the face's boundary and outside it (the erosion keeps every
/// interpolation footprint that reaches a low-resolution α ≠ 1 inside the
/// face). `I_c` is `I^c_c` with each pixel's brightness scaled by α and its
/// hue and chroma kept: α is a ratio of (gamma-encoded) grey values, so the
/// pixel's luminance is scaled by `α^2.2` in CIELAB with a* and b* held
/// ([`scale_luminance`]). Scaling the three channels by α instead tints
/// wherever one channel clips (a bright nose bridge turns grey-green).
pub fn re_shading(
    image: &Plane<[f32; 3]>,
    region: &Plane<bool>,
    n: &Plane<[f32; 3]>,
    n_c: &Plane<[f32; 3]>,
    face: &Plane<bool>,
    photo: &Plane<[f32; 3]>,
    params: &ReShadingParams,
) -> Result<Reshaded, ReShadingError> {
    let (w, h) = image.size();
    let sizes = [
        ("region", region.size()),
        ("n", n.size()),
        ("n_c", n_c.size()),
        ("face", face.size()),
        ("photo", photo.size()),
    ];
    if let Some((what, got)) = sizes.into_iter().find(|&(_, got)| got != (w, h)) {
        return Err(ReShadingError::SizeMismatch {
            what,
            got,
            expected: (w, h),
        });
    }
    let Rect { x0, y0, x1, y1 } = Rect::bounding(face).ok_or(ReShadingError::EmptyFace)?;
    let side = (x1 - x0).max(y1 - y0);
    let k = ((side + params.solve_side / 2) / params.solve_side.max(1)).max(1);
    let lo = Downsampled::new(region, n, n_c, face, photo, k, (x0, y0, x1, y1));

    let fit = fit_sh_lighting(&lo.grey, &lo.n, &lo.region, &params.fit)?;
    let light = fit.light;
    // L_0 Y_0: the mean shading over the sphere.
    let eps = 0.05 * light.0[0] * sh_basis([0.0; 3])[0];
    let [a_min, a_max] = params.alpha_range;
    // On the solver's 0–255 scale, whose tolerance is in grey levels.
    const SCALE: f32 = 255.0;
    let (wl, hl) = (lo.face.width, lo.face.height);
    let ratio = Plane::from_vec(
        wl,
        hl,
        (0..lo.face.data.len())
            .map(|p| {
                if lo.face.data[p] {
                    (light.shading(lo.n_c.data[p]).max(eps) / light.shading(lo.n.data[p]).max(eps)).clamp(a_min, a_max)
                } else {
                    1.0
                }
            })
            .collect(),
    );
    let raw = masked_blur(&ratio, &lo.face, params.smooth * side as f32 / k as f32).map(|&a| [SCALE * a]);
    let ones = Plane::filled(wl, hl, [SCALE]);
    let controlled = poisson_blend(&ones, &raw, &erode(&lo.face));
    let alpha_lo = controlled.map(|a| (a[0] / SCALE).clamp(a_min, a_max));

    let mut out = image.clone();
    let mut alpha = Plane::filled(w, h, 1.0f32);
    // The grid's full-resolution extent; its margin is all 1, so α is 1 beyond.
    let span = |origin: isize, cells: usize, len: usize| {
        let clamp = |v: isize| v.clamp(0, len as isize) as usize;
        (clamp(origin), clamp(origin + (cells * k) as isize))
    };
    let ((cx0, cx1), (cy0, cy1)) = (span(lo.origin[0], wl, w), span(lo.origin[1], hl, h));
    out.data
        .par_chunks_mut(w)
        .zip(alpha.data.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (row, arow))| {
            if (cy0..cy1).contains(&y) {
                // Full-resolution pixel centres in low-resolution pixel units.
                let v = (y as f32 + 0.5 - lo.origin[1] as f32) / k as f32;
                for (x, a) in arow.iter_mut().enumerate().take(cx1).skip(cx0) {
                    let u = (x as f32 + 0.5 - lo.origin[0] as f32) / k as f32;
                    *a = sample_bilinear(&alpha_lo, Vec2::new(u, v), Border::Replicate);
                }
            }
            // α is exactly 1 away from the face: nothing to scale there.
            for (px, &a) in row.iter_mut().zip(arow.iter()).filter(|(_, a)| **a != 1.0) {
                *px = scale_luminance(*px, a.powf(GAMMA));
            }
        });
    Ok(Reshaded {
        image: out,
        alpha,
        light,
        factor: k,
    })
}

/// The inputs on a grid of k×k blocks over the face's bounding box plus a
/// margin of two blocks, block (0, 0) starting at full-resolution `origin`.
struct Downsampled {
    origin: [isize; 2],
    /// Blocks wholly inside the face.
    face: Plane<bool>,
    /// Blocks wholly inside the face and the region.
    region: Plane<bool>,
    /// Normalized block means of n and n_c; zero off the face.
    n: Plane<[f32; 3]>,
    n_c: Plane<[f32; 3]>,
    /// Block mean of the photo's luma.
    grey: Plane<f32>,
}

impl Downsampled {
    fn new(
        region: &Plane<bool>,
        n: &Plane<[f32; 3]>,
        n_c: &Plane<[f32; 3]>,
        face: &Plane<bool>,
        photo: &Plane<[f32; 3]>,
        k: usize,
        (x0, y0, x1, y1): (usize, usize, usize, usize),
    ) -> Self {
        let (w, h) = (face.width as isize, face.height as isize);
        let origin = [x0 as isize - 2 * k as isize, y0 as isize - 2 * k as isize];
        let (wl, hl) = ((x1 - x0).div_ceil(k) + 4, (y1 - y0).div_ceil(k) + 4);
        let off = Block {
            face: false,
            region: false,
            n: [0.0; 3],
            n_c: [0.0; 3],
            grey: 0.0,
        };
        let blocks: Vec<Block> = (0..wl * hl)
            .into_par_iter()
            .map(|b| {
                let (bx, by) = (origin[0] + (b % wl * k) as isize, origin[1] + (b / wl * k) as isize);
                if bx < 0 || by < 0 || bx + k as isize > w || by + k as isize > h {
                    return off;
                }
                let (mut in_face, mut in_region) = (true, true);
                let (mut sn, mut snc, mut sg) = ([0.0f32; 3], [0.0f32; 3], 0.0f32);
                for y in by as usize..by as usize + k {
                    for x in bx as usize..bx as usize + k {
                        let p = y * face.width + x;
                        in_face &= face.data[p];
                        in_region &= region.data[p];
                        sg += luma(photo.data[p]);
                        for d in 0..3 {
                            sn[d] += n.data[p][d];
                            snc[d] += n_c.data[p][d];
                        }
                    }
                }
                if !in_face {
                    return off;
                }
                Block {
                    face: true,
                    region: in_region,
                    n: normalized(sn),
                    n_c: normalized(snc),
                    grey: sg / (k * k) as f32,
                }
            })
            .collect();
        let blocks = Plane::from_vec(wl, hl, blocks);
        Self {
            origin,
            face: blocks.map(|b| b.face),
            region: blocks.map(|b| b.region),
            n: blocks.map(|b| b.n),
            n_c: blocks.map(|b| b.n_c),
            grey: blocks.map(|b| b.grey),
        }
    }
}

#[derive(Clone, Copy)]
struct Block {
    face: bool,
    region: bool,
    n: [f32; 3],
    n_c: [f32; 3],
    grey: f32,
}

/// `v / |v|`, or zero for a zero (or non-finite) `v`.
fn normalized(v: [f32; 3]) -> [f32; 3] {
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if len > 0.0 && len.is_finite() {
        v.map(|c| c / len)
    } else {
        [0.0; 3]
    }
}

/// `mask` eroded by its 3×3 neighbourhood (the image's outside counts as off).
fn erode(mask: &Plane<bool>) -> Plane<bool> {
    let (w, h) = (mask.width, mask.height);
    let data = (0..w * h)
        .map(|p| {
            let (x, y) = (p % w, p / w);
            x > 0
                && y > 0
                && x + 1 < w
                && y + 1 < h
                && (y - 1..=y + 1).all(|yy| (x - 1..=x + 1).all(|xx| mask.data[yy * w + xx]))
        })
        .collect();
    Plane::from_vec(w, h, data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use caric_imaging::lab::{chroma_distance, srgb_to_lab};
    use caric_testkit::re_shading_scene::{Scene, light, normalize, scene};

    const W: usize = 150;
    const H: usize = 180;

    fn face_scene() -> Scene {
        scene(W, H, 126.0)
    }

    /// Face pixels with a 4-neighbour off the face.
    fn on_boundary(face: &Plane<bool>, p: usize) -> bool {
        let (x, y) = (p % W, p / W);
        let off = |a: usize, b: usize| a >= W || b >= H || !face.data[b * W + a];
        face.data[p] && (off(x.wrapping_sub(1), y) || off(x + 1, y) || off(x, y.wrapping_sub(1)) || off(x, y + 1))
    }

    fn check_outputs(out: &Reshaded, face: &Plane<bool>, params: &ReShadingParams) {
        assert_eq!(
            (out.image.width, out.image.height, out.alpha.width, out.alpha.height),
            (W, H, W, H)
        );
        assert!(
            out.image
                .data
                .iter()
                .flatten()
                .all(|c| c.is_finite() && (0.0..=255.0).contains(c))
        );
        let [lo, hi] = params.alpha_range;
        assert!(out.alpha.data.iter().all(|a| (lo..=hi).contains(a)));
        for p in 0..W * H {
            if !face.data[p] || on_boundary(face, p) {
                assert_eq!(out.alpha.data[p], 1.0, "α at ({}, {})", p % W, p / W);
            }
        }
    }

    #[test]
    fn unchanged_normals_leave_the_image_unchanged() {
        let s = face_scene();
        for solve_side in [256, 50] {
            let params = ReShadingParams {
                solve_side,
                ..Default::default()
            };
            let out = re_shading(&s.photo, &s.region, &s.n, &s.n, &s.face, &s.photo, &params).unwrap();
            check_outputs(&out, &s.face, &params);
            assert!(out.alpha.data.iter().all(|a| (a - 1.0).abs() < 1e-5));
            let pairs = out.image.data.iter().flatten().zip(s.photo.data.iter().flatten());
            assert!(pairs.into_iter().all(|(a, b)| (a - b).abs() < 1e-3));
        }
    }

    #[test]
    fn the_photos_lighting_is_recovered_and_alpha_is_one_on_the_boundary() {
        let s = face_scene();
        for (solve_side, factor) in [(256, 1), (45, 3)] {
            let params = ReShadingParams {
                solve_side,
                ..Default::default()
            };
            let out = re_shading(&s.photo, &s.region, &s.n, &s.n_c, &s.face, &s.photo, &params).unwrap();
            assert_eq!(out.factor, factor);
            check_outputs(&out, &s.face, &params);
            let (a, b) = (out.light.0, light().0);
            let cos = a.iter().zip(&b).map(|(x, y)| x * y).sum::<f32>()
                / (a.iter().map(|x| x * x).sum::<f32>() * b.iter().map(|x| x * x).sum::<f32>()).sqrt();
            assert!(cos > 0.99, "k = {factor}: {:?}", out.light);
            // On the side of the bigger nose α is the true shading ratio, less
            // the little that boundary control takes off far from the edge.
            let p = (H / 2 + 9) * W + W / 2 - 6;
            let want = light().shading(s.n_c.data[p]) / light().shading(s.n.data[p]);
            assert!(want < 0.95, "a test point in the nose's shadow: {want}");
            assert!(
                (out.alpha.data[p] - want).abs() < 0.03,
                "k = {factor}: α = {} vs {want}",
                out.alpha.data[p]
            );
        }
    }

    #[test]
    fn normals_tilted_towards_the_light_brighten_and_away_darken() {
        let s = face_scene();
        let to_light = normalize([-0.6, -0.3, -0.74]);
        // Tilt the normals of a disk on the forehead by up to 25° towards or away from the light.
        let tilt = |sign: f32| {
            let tilted = s.n.data.iter().enumerate().map(|(p, &v)| {
                let (dx, dy) = ((p % W) as f32 - 75.0, (p / W) as f32 - 55.0);
                let t = sign * 0.45 * (1.0 - (dx * dx + dy * dy) / 400.0).max(0.0);
                if v[2] < 0.0 {
                    normalize(std::array::from_fn(|d| v[d] + t * to_light[d]))
                } else {
                    v
                }
            });
            Plane::from_vec(W, H, tilted.collect())
        };
        let params = ReShadingParams::default();
        let centre = 55 * W + 75;
        for (sign, brighter) in [(1.0, true), (-1.0, false)] {
            let out = re_shading(&s.photo, &s.region, &s.n, &tilt(sign), &s.face, &s.photo, &params).unwrap();
            check_outputs(&out, &s.face, &params);
            let a = out.alpha.data[centre];
            assert!(if brighter { a > 1.1 } else { a < 0.9 }, "sign {sign}: α = {a}");
            // Far from the disk α stays near 1.
            assert!((out.alpha.data[140 * W + 75] - 1.0).abs() < 0.02);
            // The luminance scales by α^2.2, the chroma stays.
            let (before, after) = (s.photo.data[centre], out.image.data[centre]);
            let y = |c: [f32; 3]| ((srgb_to_lab(c)[0] + 16.0) / 116.0).powi(3);
            assert!(
                (y(after) / y(before) / a.powf(GAMMA) - 1.0).abs() < 1e-2,
                "{before:?} → {after:?} at α = {a}"
            );
            assert!(chroma_distance(before, after) < 0.5);
        }
    }

    /// A crease in M_c (a grown nose's side, a few pixels wide in the
    /// picture) turned away from the light: its ratio alone is a dark line
    /// drawn on the skin; blurred at the face's scale it is a soft shadow
    /// of the same darkness in all.
    #[test]
    fn a_crease_shades_as_a_soft_shadow_not_a_line() {
        let s = face_scene();
        let away = normalize([0.6, 0.3, 0.74]);
        // A vertical strip two pixels wide down the left cheek.
        let strip = |p: usize| (44..46).contains(&(p % W)) && (80..120).contains(&(p / W));
        let n_c = Plane::from_vec(
            W,
            H,
            (0..W * H)
                .map(|p| {
                    let v = s.n.data[p];
                    if strip(p) && v[2] < 0.0 {
                        normalize(std::array::from_fn(|d| v[d] + 0.9 * away[d]))
                    } else {
                        v
                    }
                })
                .collect(),
        );
        let run = |smooth: f32| {
            let params = ReShadingParams {
                smooth,
                ..Default::default()
            };
            let out = re_shading(&s.photo, &s.region, &s.n, &n_c, &s.face, &s.photo, &params).unwrap();
            check_outputs(&out, &s.face, &params);
            let row: Vec<f32> = (30..60).map(|x| out.alpha.data[100 * W + x]).collect();
            let darkest = row.iter().copied().fold(f32::INFINITY, f32::min);
            let wide = row.iter().filter(|&&a| a < 1.0 - 0.25 * (1.0 - darkest)).count();
            let mass: f32 = row.iter().map(|a| 1.0 - a).sum();
            (darkest, wide, mass)
        };
        let (line, soft) = (run(0.0), run(ReShadingParams::default().smooth));
        println!("crease: unblurred {line:?}, blurred {soft:?}");
        assert!(line.0 < 0.8 && line.1 <= 3, "the crease's own ratio: {line:?}");
        assert!(soft.0 > 1.0 - 0.5 * (1.0 - line.0), "still a line: {soft:?}");
        assert!(soft.1 >= 3 * line.1, "not spread: {soft:?}");
        assert!(
            (soft.2 - line.2).abs() < 0.25 * line.2,
            "darkness lost: {soft:?} vs {line:?}"
        );
    }

    /// Bright skin relit brighter: scaling the channels clips red and turns
    /// the skin grey-green; scaling its luminance keeps hue and chroma.
    #[test]
    fn relighting_bright_skin_keeps_its_colour() {
        let s = face_scene();
        let to_light = normalize([-0.6, -0.3, -0.74]);
        let n_c = Plane::from_vec(
            W,
            H,
            s.n.data
                .iter()
                .map(|&v| {
                    if v[2] < 0.0 {
                        normalize(std::array::from_fn(|d| v[d] + 0.5 * to_light[d]))
                    } else {
                        v
                    }
                })
                .collect(),
        );
        let skin = Plane::filled(W, H, [236.0, 188.0, 160.0]);
        let out = re_shading(
            &skin,
            &s.region,
            &s.n,
            &n_c,
            &s.face,
            &s.photo,
            &ReShadingParams::default(),
        )
        .unwrap();
        let relit: Vec<usize> = (0..W * H).filter(|&p| out.alpha.data[p] > 1.05).collect();
        assert!(relit.len() > 300, "{} pixels brightened", relit.len());
        let p95 = |mut v: Vec<f32>| {
            v.sort_by(f32::total_cmp);
            v[(v.len() - 1) * 95 / 100]
        };
        let ours = p95(relit
            .iter()
            .map(|&p| chroma_distance(skin.data[p], out.image.data[p]))
            .collect());
        let channels = p95(relit
            .iter()
            .map(|&p| chroma_distance(skin.data[p], skin.data[p].map(|c| (c * out.alpha.data[p]).min(255.0))))
            .collect());
        assert!(
            ours < 1.0 && channels > 3.0,
            "p95 Δab: ours {ours:.2}, channels scaled {channels:.2}"
        );
        let brighter = relit
            .iter()
            .filter(|&&p| srgb_to_lab(out.image.data[p])[0] > srgb_to_lab(skin.data[p])[0] + 1.0)
            .count();
        assert!(
            brighter * 10 > relit.len() * 9,
            "{brighter} of {} brighter",
            relit.len()
        );
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        let s = face_scene();
        let p = ReShadingParams::default();
        let small = Plane::filled(W - 1, H, true);
        assert_eq!(
            re_shading(&s.photo, &s.region, &s.n, &s.n, &small, &s.photo, &p),
            Err(ReShadingError::SizeMismatch {
                what: "face",
                got: (W - 1, H),
                expected: (W, H)
            })
        );
        let none = Plane::filled(W, H, false);
        assert_eq!(
            re_shading(&s.photo, &s.region, &s.n, &s.n, &none, &s.photo, &p),
            Err(ReShadingError::EmptyFace)
        );
        assert!(matches!(
            re_shading(&s.photo, &none, &s.n, &s.n, &s.face, &s.photo, &p),
            Err(ReShadingError::Fit(ShFitError::TooFewSamples { .. }))
        ));
    }
}
