//! The detection pyramid: where BlazeFace looks in a photo of any size.
//!
//! The detector was trained on the whole photo letterboxed into 128×128,
//! where it finds faces from about 16 to over 110 of its pixels wide (on a
//! portrait scaled down step by step: score 0.75 at 16 px, 0.9 and more from
//! 20 px). In a 1920-px group photo a 110-px face is 7 px there. So beside the
//! letterbox (level 0, exactly as MediaPipe runs it), the detector runs fully
//! convolutionally on the photo downscaled until the smallest face wanted is
//! [`FACE_INPUT_PX`] wide, and on each halving of that scale while it is
//! clearly finer than the letterbox's. A level wider or taller than
//! [`MAX_WINDOW`] is cut into overlapping windows, each keeping the
//! detections centred in its own part, so peak memory stays bounded on a
//! 12 MP photo. Finer levels keep only faces up to [`MAX_FACE_INPUT_PX`]:
//! larger ones are seen whole, with their context, one level coarser.

use glam::{Affine2, Vec2};

use super::blazeface::{INPUT_SIZE, STRIDE};

/// Width (input pixels) at which the detector reliably finds a face.
pub const FACE_INPUT_PX: f32 = 20.0;
/// Widest face (input pixels) a level finer than the letterbox keeps.
pub const MAX_FACE_INPUT_PX: f32 = 64.0;
/// Longest window side (input pixels).
pub const MAX_WINDOW: usize = 1024;
/// Overlap of neighbouring windows (input pixels): twice the widest face a
/// fine level keeps, so each such face lies whole, with context, in the
/// window that keeps it.
pub const OVERLAP: usize = 128;
/// A level is added only if it is this much finer than the letterbox.
const MIN_LEVEL_RATIO: f32 = 1.4;

/// What one detector run reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// The whole photo letterboxed into `INPUT_SIZE`².
    Letterbox,
    /// A `width×height` part of the level image `level` from `origin`
    /// (level pixels), zero beyond the level image.
    Level { level: usize, origin: [usize; 2] },
}

/// One detector run.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub source: Source,
    /// Input size, multiples of [`STRIDE`].
    pub width: usize,
    pub height: usize,
    /// Input pixels (continuous, pixel centres at +0.5) → photo pixels.
    pub input_to_photo: Affine2,
    /// `[x0, y0, x1, y1]` in input pixels: the detections whose box centre
    /// lies here belong to this window.
    pub keep: [f32; 4],
    /// Widest box (input pixels) this window keeps; `None`: any.
    pub max_face: Option<f32>,
}

/// The pyramid for one photo size.
#[derive(Debug, Clone, PartialEq)]
pub struct Pyramid {
    /// `#L×2`: each level image's width and height; index 0 is the
    /// letterbox, which has no level image (`[0, 0]`).
    pub levels: Vec<[usize; 2]>,
    pub windows: Vec<Window>,
}

/// The windows that find faces down to `min_face_px` photo pixels wide in a
/// `width×height` photo.
pub fn plan(width: u32, height: u32, min_face_px: f32) -> Pyramid {
    let (w, h) = (width as f32, height as f32);
    let side = w.max(h);
    let n = INPUT_SIZE as f32;
    // Level 0, as MediaPipe letterboxes (see `super::sampling` for the 0.5).
    let letterbox = Affine2::from_translation(Vec2::new(w, h) * 0.5 + Vec2::splat(0.5 - side / 2.0))
        * Affine2::from_scale(Vec2::splat(side / n));
    let all = [f32::NEG_INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::INFINITY];
    let mut pyramid = Pyramid {
        levels: vec![[0, 0]],
        windows: vec![Window {
            source: Source::Letterbox,
            width: INPUT_SIZE,
            height: INPUT_SIZE,
            input_to_photo: letterbox,
            keep: all,
            max_face: None,
        }],
    };
    let coarsest = n / side;
    let mut scale = (FACE_INPUT_PX / min_face_px.max(1.0)).min(1.0);
    let mut scales = Vec::new();
    while scale > MIN_LEVEL_RATIO * coarsest {
        scales.push(scale);
        scale /= 2.0;
    }
    for &s in scales.iter().rev() {
        let level = pyramid.levels.len();
        let (lw, lh) = (((w * s).round() as usize).max(1), ((h * s).round() as usize).max(1));
        pyramid.levels.push([lw, lh]);
        // Each axis's own scale, so that the level image spans the photo exactly.
        let (sx, sy) = (lw as f32 / w, lh as f32 / h);
        for (x0, ww, kx0, kx1) in spans(lw) {
            for (y0, wh, ky0, ky1) in spans(lh) {
                let input_to_photo = Affine2::from_scale(Vec2::new(1.0 / sx, 1.0 / sy))
                    * Affine2::from_translation(Vec2::new(x0 as f32, y0 as f32));
                pyramid.windows.push(Window {
                    source: Source::Level {
                        level,
                        origin: [x0, y0],
                    },
                    width: ww,
                    height: wh,
                    input_to_photo,
                    keep: [kx0, ky0, kx1, ky1],
                    max_face: Some(MAX_FACE_INPUT_PX),
                });
            }
        }
    }
    pyramid
}

/// Windows along one axis of `len` level pixels: `(start, size, keep_from,
/// keep_to)`, size a multiple of [`STRIDE`], keep bounds in window pixels at
/// the middle of each overlap (unbounded at the level's ends).
fn spans(len: usize) -> Vec<(usize, usize, f32, f32)> {
    let round_up = |n: usize| n.div_ceil(STRIDE) * STRIDE;
    if round_up(len) <= MAX_WINDOW {
        return vec![(0, round_up(len), f32::NEG_INFINITY, f32::INFINITY)];
    }
    let count = (len - OVERLAP).div_ceil(MAX_WINDOW - OVERLAP);
    let size = round_up((len + (count - 1) * OVERLAP).div_ceil(count)).min(MAX_WINDOW);
    let starts: Vec<usize> = (0..count).map(|i| (i * (size - OVERLAP)).min(len - size)).collect();
    (0..count)
        .map(|i| {
            let s = starts[i];
            let from = if i == 0 {
                f32::NEG_INFINITY
            } else {
                (starts[i - 1] + size + s) as f32 / 2.0 - s as f32
            };
            let to = if i + 1 == count {
                f32::INFINITY
            } else {
                (s + size + starts[i + 1]) as f32 / 2.0 - s as f32
            };
            (s, size, from, to)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_portrait_whose_faces_are_large_is_only_letterboxed() {
        // 48-px faces are 20 px in the letterbox of a 307-px photo already.
        let p = plan(300, 240, 48.0);
        assert_eq!(p.windows.len(), 1);
        assert_eq!(p.windows[0].source, Source::Letterbox);
        assert_eq!((p.windows[0].width, p.windows[0].height), (128, 128));
    }

    #[test]
    fn finer_levels_halve_down_to_the_letterbox_and_find_the_smallest_face_at_its_width() {
        let p = plan(1920, 1280, 48.0);
        // 20/48 = 0.417, 0.208, 0.104 (> 1.4 × 128/1920 = 0.093), then the letterbox.
        assert_eq!(p.levels.len(), 4);
        assert_eq!(p.levels[3], [800, 533]);
        assert_eq!(p.levels[1], [200, 133]);
        let finest = p
            .windows
            .iter()
            .find(|w| {
                w.source
                    == Source::Level {
                        level: 3,
                        origin: [0, 0],
                    }
            })
            .unwrap();
        assert_eq!((finest.width, finest.height), (800, 544));
        // A 48-px face maps to 20 input pixels there.
        let across = finest.input_to_photo.transform_vector2(Vec2::new(FACE_INPUT_PX, 0.0)).x;
        assert!((across - 48.0).abs() < 0.1, "{across}");
        // Input pixel centres map to the photo's over the whole level image.
        let corner = finest.input_to_photo.transform_point2(Vec2::new(800.0, 533.0));
        assert!((corner - Vec2::new(1920.0, 1280.0)).length() < 1e-3, "{corner}");
    }

    #[test]
    fn windows_of_a_large_photo_overlap_and_own_every_pixel_once() {
        let p = plan(4000, 3000, 48.0);
        let finest = p.levels.len() - 1;
        let [lw, lh] = p.levels[finest];
        assert_eq!([lw, lh], [1667, 1250]);
        let wins: Vec<&Window> = p
            .windows
            .iter()
            .filter(|w| matches!(w.source, Source::Level { level, .. } if level == finest))
            .collect();
        assert_eq!(wins.len(), 4, "2×2 windows of at most {MAX_WINDOW}");
        for w in &wins {
            assert!(w.width <= MAX_WINDOW && w.height <= MAX_WINDOW && w.width % STRIDE == 0 && w.height % STRIDE == 0);
        }
        // Every level pixel is kept by exactly one window, and every kept
        // face (≤ 64 px, centred in the kept part) lies inside its window.
        for x in (0..lw).step_by(7) {
            for y in (0..lh).step_by(7) {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let owners: Vec<&&Window> = wins
                    .iter()
                    .filter(|w| {
                        let Source::Level { origin, .. } = w.source else {
                            unreachable!()
                        };
                        let (u, v) = (px - origin[0] as f32, py - origin[1] as f32);
                        u >= w.keep[0] && u < w.keep[2] && v >= w.keep[1] && v < w.keep[3]
                    })
                    .collect();
                assert_eq!(owners.len(), 1, "level pixel ({x}, {y})");
                let w = owners[0];
                let Source::Level { origin, .. } = w.source else {
                    unreachable!()
                };
                let (u, v) = (px - origin[0] as f32, py - origin[1] as f32);
                let half = MAX_FACE_INPUT_PX / 2.0;
                // Cut only where the level image itself ends.
                assert!(u - half >= 0.0 || w.keep[0].is_infinite(), "({x}, {y})");
                assert!(v - half >= 0.0 || w.keep[1].is_infinite(), "({x}, {y})");
                assert!(u + half <= w.width as f32 || w.keep[2].is_infinite(), "({x}, {y})");
                assert!(v + half <= w.height as f32 || w.keep[3].is_infinite(), "({x}, {y})");
            }
        }
    }
}
