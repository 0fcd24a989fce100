//! detailEnhance (§5): the rendered caricature face I^t_c → I^f_c, its
//! stretched, blurry skin given back high-frequency detail by detailNet.
//!
//! The face's bounding box is tiled with [`PATCH`]² patches [`OVERLAP`] px
//! apart at their edges; detailNet predicts each patch's residual P_s − P_b,
//! and the residuals are blended with weights that ramp linearly from
//! 1/[`OVERLAP`] at a patch's edge to 1 at [`OVERLAP`] px in (normalised by
//! their sum), then added inside the face mask only. Predicting the residual
//! rather than the sharp patch is what keeps patch borders from showing
//! (`models/detailnet/REPORT.md`). Patches run in parallel, one ONNX session
//! per rayon thread.
//!
//! Also here: the training pair of §5 "Dataset" ([`training_pair`]), which
//! the data generator and the held-out checks both make.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use caric_imaging::image::imageops::{self, FilterType};
use caric_imaging::{Plane, RgbImage};
use rayon::prelude::*;

use crate::onnx::{OnnxError, OnnxModel, TensorSpec};
use crate::render::render;

/// The bundled model, relative to the repository.
pub const DETAILNET_FILE: &str = "models/detailnet/detailnet.onnx";

/// Where this build finds the bundled model.
pub fn default_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(DETAILNET_FILE)
}

/// Side of detailNet's square patch, px.
pub const PATCH: usize = 128;
/// Overlap of neighbouring patches, px. 16 rather than 32: a quarter fewer
/// patches (a 6 MP face's detailEnhance 0.9 → 0.7 s), the held-out face's
/// MSE to the sharp render the same to two decimals (`tests/
/// detail_enhance.rs`), and the enhanced face of the fixtures' extreme edits
/// 0.08–0.11 grey levels from 32's on average (p99 1 level, after 8-bit
/// rounding): the blend of residuals hides patch borders either way.
pub const OVERLAP: usize = 16;

const P: i64 = PATCH as i64;

#[derive(Debug, Clone, thiserror::Error)]
pub enum DetailEnhanceError {
    #[error("image is {image:?} px but its mask {mask:?}")]
    SizeMismatch { image: [usize; 2], mask: [usize; 2] },
    #[error(transparent)]
    Model(#[from] OnnxError),
}

/// detailNet through ONNX Runtime: one session per rayon thread, so patches
/// run side by side.
pub struct DetailNet {
    sessions: Vec<Mutex<OnnxModel>>,
}

impl DetailNet {
    /// Loads and checks the model at `path`: input `patch` 1×3×128×128,
    /// output `residual` 1×3×128×128, both RGB 0–255 channel-first. A
    /// missing, corrupt or wrong-shaped file is an error naming it.
    pub fn load(path: &Path) -> Result<Self, OnnxError> {
        let bytes = std::fs::read(path).map_err(|e| OnnxError::Model {
            model: path.display().to_string(),
            msg: format!("cannot read: {e}"),
        })?;
        let inputs = [TensorSpec {
            name: "patch",
            shape: &[1, 3, P, P],
        }];
        let outputs = [TensorSpec {
            name: "residual",
            shape: &[1, 3, P, P],
        }];
        let name = path.display().to_string();
        let sessions = (0..rayon::current_num_threads().max(1))
            .map(|_| OnnxModel::load(&name, &bytes, &inputs, &outputs).map(Mutex::new))
            .collect::<Result<_, _>>()?;
        Ok(Self { sessions })
    }

    /// The residual of one patch, `3×128×128` channel-first, 0–255.
    pub fn residual(&self, patch: &[f32]) -> Result<Vec<f32>, OnnxError> {
        let k = rayon::current_thread_index().unwrap_or(0) % self.sessions.len();
        // A poisoned lock only means another patch panicked; the session is intact.
        let mut model = self.sessions[k].lock().unwrap_or_else(|e| e.into_inner());
        Ok(model.run(&[patch])?.remove(0))
    }

    /// I^f_c: `image` (W×H, 0–255) with detail added inside `mask` (W×H);
    /// outside the mask the pixels are `image`'s own.
    pub fn enhance(&self, image: &Plane<[f32; 3]>, mask: &Plane<bool>) -> Result<Plane<[f32; 3]>, DetailEnhanceError> {
        enhance_with(image, mask, |p| self.residual(p))
    }
}

/// [`DetailNet::enhance`] with any per-patch `residual` (3×P×P → 3×P×P).
fn enhance_with(
    image: &Plane<[f32; 3]>,
    mask: &Plane<bool>,
    residual: impl Fn(&[f32]) -> Result<Vec<f32>, OnnxError> + Sync,
) -> Result<Plane<[f32; 3]>, DetailEnhanceError> {
    let (w, h) = image.size();
    if mask.size() != (w, h) {
        return Err(DetailEnhanceError::SizeMismatch {
            image: [w, h],
            mask: [mask.width, mask.height],
        });
    }
    let origins = patch_origins(mask);
    if origins.is_empty() {
        return Ok(image.clone());
    }
    let residuals = origins
        .par_iter()
        .map(|&at| residual(&patch(image, at)))
        .collect::<Result<Vec<_>, _>>()?;
    let ramp: Vec<f32> = (0..PATCH).map(ramp_weight).collect();
    let (mut acc, mut weight) = (vec![[0.0f32; 3]; w * h], vec![0.0f32; w * h]);
    for (at, r) in origins.iter().zip(&residuals) {
        for dy in 0..PATCH.min(h - at[1]) {
            for dx in 0..PATCH.min(w - at[0]) {
                let (i, q) = (image.index(at[0] + dx, at[1] + dy), dy * PATCH + dx);
                let wt = ramp[dx] * ramp[dy];
                (0..3).for_each(|c| acc[i][c] += wt * r[c * PATCH * PATCH + q]);
                weight[i] += wt;
            }
        }
    }
    let data = (0..w * h)
        .map(|i| {
            let p = image.data[i];
            if mask.data[i] && weight[i] > 0.0 {
                std::array::from_fn(|c| (p[c] + acc[i][c] / weight[i]).clamp(0.0, 255.0))
            } else {
                p
            }
        })
        .collect();
    Ok(Plane::from_vec(w, h, data))
}

/// Top-left corners of serving's patches over `mask` (W×H), row by row;
/// none for an empty mask.
/// A patch of the box that holds no pixel of the mask (a corner of an
/// oval face's box) is left out: only the mask's pixels take residuals.
pub fn patch_origins(mask: &Plane<bool>) -> Vec<[usize; 2]> {
    let Some([cols, rows]) = tiles(mask, PATCH - OVERLAP) else {
        return Vec::new();
    };
    let touches = |at: [usize; 2]| {
        (at[1]..(at[1] + PATCH).min(mask.height))
            .any(|y| mask.data[y * mask.width + at[0]..][..PATCH.min(mask.width - at[0])].contains(&true))
    };
    rows.iter()
        .flat_map(|&y| cols.iter().map(move |&x| [x, y]))
        .filter(|&at| touches(at))
        .collect()
}

/// Blending weight at `t` px into a patch along one axis: a linear ramp over
/// the overlap, never 0 so a lone patch's edge still counts.
fn ramp_weight(t: usize) -> f32 {
    let d = (t.min(PATCH - 1 - t) as f32 + 0.5) / OVERLAP as f32;
    d.clamp(1.0 / OVERLAP as f32, 1.0)
}

/// Patch origins `[columns, rows]` `stride` apart over the mask's bounding
/// box, the last flush with its end; the box is grown to a patch where it is
/// smaller and kept inside the image where the image is large enough. None
/// for an empty mask.
fn tiles(mask: &Plane<bool>, stride: usize) -> Option<[Vec<usize>; 2]> {
    let (w, h) = (mask.width, mask.height);
    let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
    for (i, _) in mask.data.iter().enumerate().filter(|(_, m)| **m) {
        let p = [i % w, i / w];
        (0..2).for_each(|k| (lo[k], hi[k]) = (lo[k].min(p[k]), hi[k].max(p[k] + 1)));
    }
    (hi[0] > 0).then(|| {
        [0, 1].map(|k| {
            let n = [w, h][k];
            let start = lo[k].min(n.saturating_sub(PATCH));
            let end = hi[k].max(start + PATCH);
            let mut s: Vec<usize> = (start..end - PATCH).step_by(stride).collect();
            s.push(end - PATCH);
            s
        })
    })
}

/// The `PATCH²` window of `image` at `at`, channel-first, 0 past the image.
fn patch(image: &Plane<[f32; 3]>, at: [usize; 2]) -> Vec<f32> {
    let mut out = vec![0.0f32; 3 * PATCH * PATCH];
    for dy in 0..PATCH.min(image.height - at[1]) {
        for dx in 0..PATCH.min(image.width - at[0]) {
            let p = image.get(at[0] + dx, at[1] + dy);
            (0..3).for_each(|c| out[c * PATCH * PATCH + dy * PATCH + dx] = p[c]);
        }
    }
    out
}

/// A §5 "Dataset" pair of one exaggerated face X at level `s` (per axis),
/// `w × h`.
#[derive(Debug, Clone)]
pub struct TrainingPair {
    /// I_b: X textured from the photo downsampled by `s` (I_d; by `s[0]`
    /// along x and `s[1]` along y), at I_d's scale.
    pub blurry: Plane<[f32; 3]>,
    /// I_s: X textured from the full photo at the same scale, each pixel the
    /// mean of k×k samples over its footprint (k = ⌈max s⌉, at least 2), so
    /// it does not alias.
    pub sharp: Plane<[f32; 3]>,
    /// Pixels X covers (the same in both).
    pub mask: Plane<bool>,
}

/// Margin around X in the pair, px of I_d.
const PAIR_MARGIN: f32 = 4.0;
/// Margin of the photo crop around M, photo px.
const CROP_MARGIN: f32 = 16.0;

/// The pair of X (`x2xyz: #V×3` photo px) at level `s` (each ≥ 1: x, y),
/// textured through M's photo positions `m2xy: #V×2` from `photo`, for
/// `tri2vtx: #F×3`; the window is X's bounding box at I_d's scale plus a
/// small margin. Unequal levels stand for skin stretched along one axis: I_b
/// lacks more detail along it.
pub fn training_pair(
    photo: &RgbImage,
    m2xy: &[[f32; 2]],
    x2xyz: &[[f32; 3]],
    tri2vtx: &[[usize; 3]],
    s: [f64; 2],
) -> TrainingPair {
    let s = s.map(|v| v as f32);
    let x2xyz = &x2xyz[..m2xy.len()];
    let bounds = |v: &mut dyn Iterator<Item = [f32; 2]>| {
        v.fold([[f32::INFINITY; 2], [f32::NEG_INFINITY; 2]], |[lo, hi], p| {
            [[lo[0].min(p[0]), lo[1].min(p[1])], [hi[0].max(p[0]), hi[1].max(p[1])]]
        })
    };
    // The photo around M: every texture coordinate falls inside it.
    let [mlo, mhi] = bounds(&mut m2xy.iter().copied());
    let size = [photo.width() as f32, photo.height() as f32];
    let lo = [0, 1].map(|k| (mlo[k] - CROP_MARGIN).floor().clamp(0.0, size[k] - 1.0));
    let hi = [0, 1].map(|k| (mhi[k] + CROP_MARGIN).ceil().clamp(lo[k] + 1.0, size[k]));
    let crop = imageops::crop_imm(
        photo,
        lo[0] as u32,
        lo[1] as u32,
        (hi[0] - lo[0]) as u32,
        (hi[1] - lo[1]) as u32,
    )
    .to_image();
    let (cw, ch) = (crop.width() as f32, crop.height() as f32);
    let (dw, dh) = ((cw / s[0]).round().max(1.0), (ch / s[1]).round().max(1.0));
    // The triangle filter widens with the ratio: an area-weighted downsample.
    let small = Plane::from_rgb(&imageops::resize(&crop, dw as u32, dh as u32, FilterType::Triangle));
    let uv_full: Vec<[f32; 2]> = m2xy.iter().map(|p| [p[0] - lo[0], p[1] - lo[1]]).collect();
    let uv_small: Vec<[f32; 2]> = uv_full.iter().map(|p| [p[0] * dw / cw, p[1] * dh / ch]).collect();
    let [xlo, xhi] = bounds(&mut x2xyz.iter().map(|p| [p[0] / s[0], p[1] / s[1]]));
    let o = xlo.map(|v| v.floor() - PAIR_MARGIN);
    let (w, h) = (
        (xhi[0].ceil() + PAIR_MARGIN - o[0]) as usize,
        (xhi[1].ceil() + PAIR_MARGIN - o[1]) as usize,
    );
    let at_small: Vec<[f32; 3]> = x2xyz
        .iter()
        .map(|p| [p[0] / s[0] - o[0], p[1] / s[1] - o[1], p[2] / s[0]])
        .collect();
    let b = render(&small, &uv_small, None, &at_small, tri2vtx, w, h);
    let k = (s[0].max(s[1]).ceil() as usize).max(2);
    let at_fine: Vec<[f32; 3]> = at_small.iter().map(|p| p.map(|c| c * k as f32)).collect();
    let fine = render(&Plane::from_rgb(&crop), &uv_full, None, &at_fine, tri2vtx, w * k, h * k);
    let sharp = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if !b.mask.data[i] {
                return [0.0; 3];
            }
            let (mut sum, mut n) = ([0.0f32; 3], 0.0f32);
            for fy in y * k..(y + 1) * k {
                for fx in x * k..(x + 1) * k {
                    let j = fine.color.index(fx, fy);
                    if fine.mask.data[j] {
                        (0..3).for_each(|c| sum[c] += fine.color.data[j][c]);
                        n += 1.0;
                    }
                }
            }
            // A rim pixel none of whose samples is covered keeps I_b: no residual.
            if n > 0.0 { sum.map(|v| v / n) } else { b.color.data[i] }
        })
        .collect();
    TrainingPair {
        blurry: b.color,
        sharp: Plane::from_vec(w, h, sharp),
        mask: b.mask,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w × h` image with a pattern and a disc-shaped mask.
    fn scene(w: usize, h: usize, centre: [f32; 2], radius: f32) -> (Plane<[f32; 3]>, Plane<bool>) {
        let img = Plane::from_vec(
            w,
            h,
            (0..w * h)
                .map(|i| [(i % w) as f32 % 256.0, (i / w) as f32 % 256.0, 200.0])
                .collect(),
        );
        let mask = Plane::from_vec(
            w,
            h,
            (0..w * h)
                .map(|i| ((i % w) as f32 + 0.5 - centre[0]).hypot((i / w) as f32 + 0.5 - centre[1]) < radius)
                .collect(),
        );
        (img, mask)
    }

    #[test]
    fn tiles_cover_the_mask_box_with_the_overlap_and_stay_inside() {
        let (_, mask) = scene(500, 400, [250.0, 180.0], 150.0);
        let [cols, rows] = tiles(&mask, PATCH - OVERLAP).unwrap();
        assert_eq!((cols[0], *cols.last().unwrap() + PATCH), (100, 400), "{cols:?}");
        assert_eq!((rows[0], *rows.last().unwrap() + PATCH), (30, 330), "{rows:?}");
        for s in [&cols, &rows] {
            assert!(
                s.windows(2).all(|p| p[1] > p[0] && p[1] - p[0] <= PATCH - OVERLAP),
                "{s:?}"
            );
        }
        // A small face near a corner of a small image: one patch, inside when it can be.
        let (_, corner) = scene(150, 100, [140.0, 10.0], 8.0);
        assert_eq!(tiles(&corner, PATCH - OVERLAP).unwrap(), [vec![22], vec![0]]);
        assert!(tiles(&Plane::filled(10, 10, false), 96).is_none());
    }

    #[test]
    fn patches_cover_every_mask_pixel_and_skip_the_box_s_empty_corners() {
        let (_, mask) = scene(1400, 1400, [700.0, 700.0], 600.0);
        let [cols, rows] = tiles(&mask, PATCH - OVERLAP).unwrap();
        let origins = patch_origins(&mask);
        assert!(
            origins.len() < cols.len() * rows.len(),
            "{} of {}",
            origins.len(),
            cols.len() * rows.len()
        );
        let covered = |x: usize, y: usize| {
            origins
                .iter()
                .any(|o| (o[0]..o[0] + PATCH).contains(&x) && (o[1]..o[1] + PATCH).contains(&y))
        };
        for y in (0..1400).step_by(7) {
            for x in (0..1400).step_by(7) {
                assert!(!mask.data[y * 1400 + x] || covered(x, y), "({x}, {y})");
            }
        }
        assert!(!covered(101, 101), "the box's corner holds no mask pixel");
    }

    #[test]
    fn blending_adds_a_constant_residual_exactly_and_only_inside_the_mask() {
        for (w, h) in [(500, 400), (90, 70)] {
            let (img, mask) = scene(w, h, [w as f32 * 0.5, h as f32 * 0.45], w.min(h) as f32 * 0.4);
            let out = enhance_with(&img, &mask, |p| Ok(vec![10.0; p.len()])).unwrap();
            for i in 0..w * h {
                let want = if mask.data[i] {
                    img.data[i].map(|c| (c + 10.0).min(255.0))
                } else {
                    img.data[i]
                };
                assert!(
                    (0..3).all(|c| (out.data[i][c] - want[c]).abs() < 1e-3),
                    "{w}×{h} pixel {i}"
                );
            }
        }
        let (img, _) = scene(64, 64, [32.0, 32.0], 20.0);
        let small = Plane::filled(63, 64, false);
        assert!(matches!(
            enhance_with(&img, &small, |p| Ok(p.to_vec())),
            Err(DetailEnhanceError::SizeMismatch { .. })
        ));
        // The ramps: symmetric, full weight past the overlap, never zero.
        assert!((0..PATCH).all(|t| ramp_weight(t) == ramp_weight(PATCH - 1 - t) && ramp_weight(t) > 0.0));
        assert!(ramp_weight(OVERLAP) == 1.0 && ramp_weight(0) < ramp_weight(OVERLAP / 2));
    }
}
