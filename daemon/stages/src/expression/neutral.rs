//! M⁰, the neutral face (§4.3): the fitted face M with the expression the
//! blendshape model reads in the photo taken off through the rig.

use glam::Vec3;

use crate::expression::rig::MAX_TAKE_OFF;
use crate::expression::{BlendshapeError, BlendshapeNet, Blendshapes, ExpressionRig, RigError, RigShape};
use crate::face_topology::FaceTopology;
use crate::shape_rec::{FaceFit, FaceFrame, NUM_IRIS_POINTS};

/// The most of each rig shape the model may read on a neutral face. Open
/// eyes read a blink of 0.25–0.30 on the fixtures (MediaPipe's own reading
/// too), so a blink counts as neutral below 0.35; every other shape below
/// 0.15.
pub fn neutral_reading(shape: RigShape) -> f32 {
    match shape {
        RigShape::EyeBlinkLeft | RigShape::EyeBlinkRight => 0.35,
        _ => 0.15,
    }
}

/// What [`neutral_face`] found.
#[derive(Debug, Clone)]
pub struct NeutralFace {
    /// M⁰'s base vertices, `#468×3` canonical mm.
    pub vtx2xyz: Vec<Vec3>,
    /// The rig's weights that took the expression off (each ≤ 0; absent
    /// shapes untouched).
    pub weights: Vec<(RigShape, f32)>,
    /// The model's reading of the photo's face, and of M⁰.
    pub photo: Blendshapes,
    pub neutral: Blendshapes,
}

/// The shapes taken off together, a side's with the other's.
const GROUPS: [&[RigShape]; 8] = [
    &[RigShape::JawOpen],
    &[RigShape::MouthSmileLeft, RigShape::MouthSmileRight],
    &[RigShape::MouthPucker],
    &[RigShape::EyeBlinkLeft, RigShape::EyeBlinkRight],
    &[RigShape::EyeWideLeft, RigShape::EyeWideRight],
    &[RigShape::BrowInnerUp],
    &[RigShape::BrowOuterUpLeft, RigShape::BrowOuterUpRight],
    &[RigShape::MouthStretchLeft, RigShape::MouthStretchRight],
];

/// Bisection steps per group and round, and rounds over the groups (the
/// shapes' readings depend a little on one another).
const STEPS: usize = 10;
const ROUNDS: usize = 3;

/// M⁰ of the face the `rig` was built on, seen through `frame` with its
/// `irises: #10×3` (canonical mm): each rig shape the model reads above
/// [`neutral_reading`] run backwards (a negative weight, found by bisection;
/// a side's and the other's together) until the model reads it just under
/// that, the others held, in a few rounds. A face that reads neutral
/// already is M itself, exactly.
pub fn neutral_face(
    rig: &ExpressionRig,
    irises: &[Vec3],
    frame: &FaceFrame,
    net: &BlendshapeNet,
) -> Result<NeutralFace, BlendshapeError> {
    let read = |weights: &[(RigShape, f32)]| net.measure_canonical(frame, &rig.apply(weights), irises);
    let photo = read(&[])?;
    let mut weights: Vec<(RigShape, f32)> = Vec::new();
    let mut now = photo;
    let above = |b: &Blendshapes, s: RigShape| b.get(s.name()).unwrap_or(0.0) >= neutral_reading(s);
    for _ in 0..ROUNDS {
        for group in GROUPS {
            // The group's shapes read above neutral take one weight, so
            // that a smile on both sides comes off both alike.
            let active: Vec<RigShape> = group.iter().copied().filter(|&s| above(&now, s)).collect();
            if active.is_empty() {
                continue;
            }
            let at = |u: f32| -> Vec<(RigShape, f32)> {
                let mut w: Vec<_> = weights.iter().copied().filter(|(s, _)| !active.contains(s)).collect();
                w.extend(active.iter().map(|&s| (s, u)));
                w
            };
            // The least backwards weight that reads all of them as neutral.
            let start = weights
                .iter()
                .filter(|(s, _)| active.contains(s))
                .map(|w| w.1)
                .fold(0.0f32, f32::min);
            let (mut ok, mut short) = (-MAX_TAKE_OFF, start);
            for _ in 0..STEPS {
                let mid = 0.5 * (ok + short);
                let b = read(&at(mid))?;
                if active.iter().all(|&s| !above(&b, s)) {
                    ok = mid;
                } else {
                    short = mid;
                }
            }
            weights = at(ok);
            now = read(&weights)?;
        }
    }
    Ok(NeutralFace {
        vtx2xyz: rig.apply(&weights),
        weights,
        photo,
        neutral: now,
    })
}

#[derive(Debug, thiserror::Error)]
pub enum NeutralError {
    #[error(transparent)]
    Rig(#[from] RigError),
    #[error(transparent)]
    Blendshapes(#[from] BlendshapeError),
}

/// [`neutral_face`] of a fit (its landmarks, irises and frame), with M⁰'s
/// base vertices back in photo pixels (`#468×3`, z as the fit's).
pub fn neutral_of_fit(
    topology: &FaceTopology,
    fit: &FaceFit,
    net: &BlendshapeNet,
) -> Result<(NeutralFace, Vec<[f32; 3]>), NeutralError> {
    if fit.landmarks.irises.len() != NUM_IRIS_POINTS {
        return Err(BlendshapeError::NoIrises.into());
    }
    let canon = |v: &[[f32; 3]]| -> Vec<Vec3> { v.iter().map(|&p| fit.frame.to_canonical(Vec3::from(p))).collect() };
    let rig = ExpressionRig::new(topology, &canon(&fit.landmarks.vtx2xyz))?;
    let m0 = neutral_face(&rig, &canon(&fit.landmarks.irises), &fit.frame, net)?;
    let photo = m0.vtx2xyz.iter().map(|&c| fit.frame.to_photo(c).to_array()).collect();
    Ok((m0, photo))
}
