//! Feature curves projected from a face mesh, in two views.
//!
//! * Frontal: the photo itself, x right and y down in photo pixels.
//! * Side: the same face turned 90° about its own vertical axis (the frame's
//!   y axis) so that the subject's left cheek faces the camera, seen
//!   orthographically at the photo's scale and centred where the face's
//!   centre is in the photo: `u = t_x + c_z`, `v = t_y + c_y`, where
//!   `c = Rᵀ(p − t)` is the point in the face's own axes (photo pixels) and
//!   `t` the face centre. The face looks toward −u (image left); the profile
//!   is the face's midline, which is its outline from that camera.

use glam::{Vec2, Vec3};

use crate::face_topology::{CurveName, MeshLevel, VertexCurve};
use crate::shape_rec::FaceFrame;

/// A 2D polyline in a view's pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    pub closed: bool,
    pub points: Vec<[f32; 2]>,
}

/// Named polylines of one view, in a fixed order.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureCurves {
    pub curves: Vec<(&'static str, Polyline)>,
}

impl FeatureCurves {
    pub fn get(&self, key: &str) -> Option<&Polyline> {
        self.curves.iter().find(|(k, _)| *k == key).map(|(_, c)| c)
    }
}

/// Curves the side view shows: the profile and the features on the side
/// facing its camera.
pub const SIDE_CURVES: [CurveName; 5] = [
    CurveName::LeftEye,
    CurveName::LeftEyebrow,
    CurveName::Nose,
    CurveName::LipsOuter,
    CurveName::LipsInner,
];

/// The side view's camera for a face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideView {
    pub frame: FaceFrame,
}

impl SideView {
    /// A photo-space point in the side view's pixels.
    pub fn project(&self, p: Vec3) -> Vec2 {
        let f = &self.frame;
        Vec2::new(f.translation.x, f.translation.y) + self.project_move(p - f.translation)
    }

    /// A photo-space move (a difference of points) in the side view's
    /// pixels: the face's own z and y.
    pub fn project_move(&self, d: Vec3) -> Vec2 {
        let c = self.frame.rotation.transpose() * d;
        Vec2::new(c.z, c.y)
    }
}

pub use caric_session::View;

/// The curves `view` shows, as vertex lists of `level`: the front view's
/// are [`CurveName::ALL`]; the side view's are `profile` (the midline,
/// forehead to chin) and [`SIDE_CURVES`]. Each curve's points correspond one
/// to one to these vertices.
pub fn view_curves(level: &MeshLevel, view: View) -> Vec<(&'static str, VertexCurve)> {
    match view {
        View::Front => level.curves.iter().map(|(name, c)| (name.key(), c.clone())).collect(),
        View::Side => std::iter::once((
            "profile",
            VertexCurve {
                closed: false,
                vertices: level.midline.concat(),
            },
        ))
        .chain(SIDE_CURVES.iter().map(|&name| (name.key(), level.curve(name).clone())))
        .collect(),
    }
}

/// Every vertex a view's curves run through (its handles).
pub fn view_vertices(level: &MeshLevel, view: View) -> Vec<usize> {
    let mut v: Vec<usize> = view_curves(level, view)
        .into_iter()
        .flat_map(|(_, c)| c.vertices)
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn project(level: &MeshLevel, view: View, to_2d: impl Fn(usize) -> [f32; 2]) -> FeatureCurves {
    let curves = view_curves(level, view)
        .into_iter()
        .map(|(key, c)| {
            (
                key,
                Polyline {
                    closed: c.closed,
                    points: c.vertices.iter().map(|&i| to_2d(i)).collect(),
                },
            )
        })
        .collect();
    FeatureCurves { curves }
}

/// The feature curves of `level` with positions `vtx2xyz: #V×3` (photo
/// pixels), as seen in the photo.
pub fn front_curves(level: &MeshLevel, vtx2xyz: &[[f32; 3]]) -> FeatureCurves {
    project(level, View::Front, |i| [vtx2xyz[i][0], vtx2xyz[i][1]])
}

/// The side view's curves: `profile` (forehead to chin) and [`SIDE_CURVES`].
pub fn side_curves(level: &MeshLevel, view: &SideView, vtx2xyz: &[[f32; 3]]) -> FeatureCurves {
    project(level, View::Side, |i| view.project(Vec3::from(vtx2xyz[i])).to_array())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Mat3;

    #[test]
    fn side_view_turns_depth_into_image_x() {
        let frame = FaceFrame {
            rotation: Mat3::IDENTITY,
            scale: 2.0,
            translation: Vec3::new(100.0, 200.0, 0.0),
        };
        let view = SideView { frame };
        // A point 30 px toward the camera (z < 0) and 10 px below the centre.
        assert_eq!(view.project(Vec3::new(140.0, 210.0, -30.0)), Vec2::new(70.0, 210.0));
        // Sideways offsets vanish: the camera looks along the face's x axis.
        assert_eq!(view.project(Vec3::new(60.0, 200.0, 0.0)), Vec2::new(100.0, 200.0));
    }
}
