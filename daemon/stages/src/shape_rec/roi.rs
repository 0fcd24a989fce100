//! The rotated square crop the landmark model sees, as MediaPipe builds it
//! from a detection or from the landmarks of an earlier fit: centred on the
//! box, 1.5× its longer side, rotated so the eyes are level.

use glam::{Affine2, Mat2, Vec2};

/// Scale of the crop around the detector's box (or the landmarks' box).
pub const BOX_SCALE: f32 = 1.5;
/// The landmarks whose line sets a refit crop's rotation, as in MediaPipe's
/// face_landmarks_to_roi: the outer corners of the right and left eye.
pub const RIGHT_EYE_OUTER: usize = 33;
pub const LEFT_EYE_OUTER: usize = 263;

/// A rotated square in photo pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceRoi {
    pub center: Vec2,
    /// Side length in photo pixels.
    pub size: f32,
    /// Angle of the crop's x axis in the photo (radians, y down, so positive
    /// turns clockwise on screen).
    pub rotation: f32,
}

impl FaceRoi {
    /// From a detector box and the two eyes (all in photo pixels).
    pub fn from_detection(bbox: [f32; 4], right_eye: Vec2, left_eye: Vec2) -> Self {
        let center = Vec2::new(bbox[0] + bbox[2], bbox[1] + bbox[3]) * 0.5;
        let size = BOX_SCALE * (bbox[2] - bbox[0]).max(bbox[3] - bbox[1]);
        // The subject's right eye is on the image's left: the crop's x axis
        // runs from it to the left eye.
        let d = left_eye - right_eye;
        Self {
            center,
            size,
            rotation: d.y.atan2(d.x),
        }
    }

    /// From a fit's landmarks (`vtx2xyz: #468×3`, photo pixels): rotated so
    /// the outer eye corners are level, around the landmarks' box in that
    /// rotated frame. (MediaPipe boxes them in the photo's axes, which makes
    /// the crop of a head rolled 30° about a third larger than the face.)
    pub fn from_landmarks(vtx2xyz: &[[f32; 3]]) -> Self {
        let eye = |i: usize| Vec2::new(vtx2xyz[i][0], vtx2xyz[i][1]);
        let d = eye(LEFT_EYE_OUTER) - eye(RIGHT_EYE_OUTER);
        let rotation = d.y.atan2(d.x);
        let to_face = Mat2::from_angle(-rotation);
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for p in vtx2xyz {
            let q = to_face * Vec2::new(p[0], p[1]);
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let side = hi - lo;
        Self {
            center: Mat2::from_angle(rotation) * (lo + hi) * 0.5,
            size: BOX_SCALE * side.x.max(side.y),
            rotation,
        }
    }

    /// Maps a point of an `n×n` crop (crop pixels, continuous) to the photo.
    pub fn crop_to_photo(&self, n: usize) -> Affine2 {
        let rot = Mat2::from_angle(self.rotation);
        let s = self.size / n as f32;
        // photo = centre + R · s · (q − n/2)
        Affine2::from_mat2_translation(
            rot * Mat2::from_diagonal(Vec2::splat(s)),
            self.center - rot * Vec2::splat(s * n as f32 / 2.0),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_corners_land_on_the_rotated_square() {
        let roi = FaceRoi::from_detection(
            [100.0, 200.0, 200.0, 260.0],
            Vec2::new(120.0, 220.0),
            Vec2::new(180.0, 280.0),
        );
        assert_eq!(roi.center, Vec2::new(150.0, 230.0));
        assert_eq!(roi.size, 150.0);
        assert!((roi.rotation - std::f32::consts::FRAC_PI_4).abs() < 1e-6);
        let m = roi.crop_to_photo(192);
        assert!((m.transform_point2(Vec2::splat(96.0)) - roi.center).length() < 1e-4);
        // The crop's x axis follows the eye line (45° down to the right).
        let along = m.transform_point2(Vec2::new(192.0, 96.0)) - roi.center;
        assert!((along - Vec2::new(75.0, 75.0) / 2f32.sqrt()).length() < 1e-3);
    }

    #[test]
    fn a_crop_from_landmarks_boxes_them_in_the_frame_of_the_level_eyes() {
        // A 100×60 face (eyes level at its middle) rolled 30°, centred at (150, 230).
        let roll = Mat2::from_angle(30f32.to_radians());
        let at = |x: f32, y: f32| {
            let p = roll * Vec2::new(x, y) + Vec2::new(150.0, 230.0);
            [p.x, p.y, 0.0]
        };
        let mut lm = vec![at(0.0, 0.0); 468];
        lm[0] = at(-50.0, -30.0);
        lm[1] = at(50.0, 30.0);
        lm[2] = at(-50.0, 30.0);
        lm[RIGHT_EYE_OUTER] = at(-30.0, 0.0);
        lm[LEFT_EYE_OUTER] = at(30.0, 0.0);
        let roi = FaceRoi::from_landmarks(&lm);
        assert!((roi.center - Vec2::new(150.0, 230.0)).length() < 1e-3, "{}", roi.center);
        assert!((roi.size - 150.0).abs() < 1e-3, "{}", roi.size);
        assert!((roi.rotation - 30f32.to_radians()).abs() < 1e-5);
    }
}
