//! A canonical 3D frame for a fitted face: rotation, scale and translation
//! that take the face from photo pixels to the canonical face frame:
//! rotation removed, centred, millimetres with a 63 mm distance between the
//! eye centres (an adult average; every "mm" in the project means this
//! frame).
//!
//! Built from the mesh's own symmetry, so no template is needed: the x axis
//! is the mean direction from each right-side vertex to its mirror on the
//! left, the y axis follows the midline from forehead to chin, z = x × y
//! points away from the camera, as the photo's own axes do (x right, y down).

use glam::{Mat3, Vec3};

/// The inter-ocular distance of an adult average, in mm.
pub const INTEROCULAR_MM: f32 = 63.0;

/// `photo = scale · rotation · canonical + translation` (photo pixels, z as
/// the landmark model gives it, scaled like x; canonical in mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaceFrame {
    /// Columns: the face's x (subject's right → left), y (forehead → chin)
    /// and z (into the photo) axes in photo coordinates.
    pub rotation: Mat3,
    /// Photo pixels per canonical millimetre.
    pub scale: f32,
    /// The face's centre (mean of the base vertices) in photo coordinates.
    pub translation: Vec3,
}

impl FaceFrame {
    /// The frame of `vtx2xyz: #V×3` (the 468 base vertices), with `mirror`
    /// pairs, `midline` vertices ordered forehead to chin, and the two eye
    /// contours. `None` for a degenerate face.
    pub fn fit(
        vtx2xyz: &[[f32; 3]],
        mirror: &[usize],
        midline: &[usize],
        right_eye: &[usize],
        left_eye: &[usize],
    ) -> Option<Self> {
        let p = |i: usize| Vec3::from(vtx2xyz[i]);
        let mean = |ids: &[usize]| ids.iter().map(|&i| p(i)).sum::<Vec3>() / ids.len() as f32;
        let (right, left) = (mean(right_eye), mean(left_eye));
        // Pairs oriented right → left by the eye direction, so the sum of
        // vectors never cancels.
        let eye_dir = left - right;
        let x: Vec3 = (0..vtx2xyz.len())
            .filter(|&i| mirror[i] != i)
            .map(|i| p(i) - p(mirror[i]))
            .map(|d| if d.dot(eye_dir) >= 0.0 { d } else { -d })
            .sum::<Vec3>()
            .try_normalize()?;
        // Midline direction: the principal axis of its points, forehead to chin.
        let c = mean(midline);
        let top_to_bottom = p(*midline.last()?) - p(midline[0]);
        let mut y = top_to_bottom;
        for _ in 0..8 {
            let mut next = Vec3::ZERO;
            for &i in midline {
                let d = p(i) - c;
                next += d * d.dot(y);
            }
            y = next.try_normalize()?;
        }
        if y.dot(top_to_bottom) < 0.0 {
            y = -y;
        }
        let y = (y - x * x.dot(y)).try_normalize()?;
        let z = x.cross(y);
        let interocular = (left - right).length();
        if !(interocular > 0.0 && interocular.is_finite()) {
            return None;
        }
        let translation = vtx2xyz.iter().map(|&v| Vec3::from(v)).sum::<Vec3>() / vtx2xyz.len() as f32;
        Some(Self {
            rotation: Mat3::from_cols(x, y, z),
            scale: interocular / INTEROCULAR_MM,
            translation,
        })
    }

    /// Photo coordinates → canonical mm.
    pub fn to_canonical(&self, p: Vec3) -> Vec3 {
        self.rotation.transpose() * (p - self.translation) / self.scale
    }

    /// Canonical mm → photo coordinates.
    pub fn to_photo(&self, c: Vec3) -> Vec3 {
        self.rotation * (c * self.scale) + self.translation
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_similarity() {
        // A symmetric toy face: pairs (±x, y, z), a midline, two "eyes".
        let canon: Vec<Vec3> = vec![
            Vec3::new(-31.5, 0.0, 0.0),
            Vec3::new(31.5, 0.0, 0.0),
            Vec3::new(-40.0, 50.0, 20.0),
            Vec3::new(40.0, 50.0, 20.0),
            Vec3::new(0.0, -40.0, -10.0),
            Vec3::new(0.0, 20.0, -25.0),
            Vec3::new(0.0, 80.0, -5.0),
        ];
        let mirror = vec![1, 0, 3, 2, 4, 5, 6];
        let rot = Mat3::from_rotation_y(0.4) * Mat3::from_rotation_z(-0.2) * Mat3::from_rotation_x(0.1);
        let (s, t) = (3.0, Vec3::new(400.0, 300.0, 5.0));
        let photo: Vec<[f32; 3]> = canon.iter().map(|&c| (rot * c * s + t).to_array()).collect();
        let f = FaceFrame::fit(&photo, &mirror, &[4, 5, 6], &[0], &[1]).unwrap();
        assert!((f.scale - s).abs() < 1e-4);
        // x is exact (all pairs agree); y is the midline's principal axis,
        // which for this toy midline is not exactly the canonical y: check x
        // and that the frame is a proper rotation.
        assert!((f.rotation.x_axis - rot.x_axis).length() < 1e-5);
        assert!((f.rotation.determinant() - 1.0).abs() < 1e-5);
        let back = f.to_canonical(f.to_photo(Vec3::new(1.0, 2.0, 3.0)));
        assert!((back - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-4);
    }
}
