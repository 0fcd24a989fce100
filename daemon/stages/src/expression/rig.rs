//! An expression rig on the face mesh: displacement fields in the canonical
//! frame (mm; x the subject's right → left, y forehead → chin, z into the
//! photo) for the shapes a caricaturist draws, each named as MediaPipe's
//! blendshape it makes the face show and sized like a real face's.
//!
//! Each field is built per face, on its own base mesh (468 vertices): a few
//! handle vertices get their displacement at weight 1 (a mouth corner up and
//! out, an upper eyelid onto the lower), the face beyond the shape's reach
//! stays, and the rest follows harmonically ([`harmonic`]; the brows
//! smoothly, k = 2, over a wider reach: a raised brow lifts the forehead,
//! and the point handles of k = 1 drew a crease at each). The jaw is a
//! rotation about a hinge axis behind the cheeks instead, by an angle that
//! fades harmonically from the chin and the lower lip (whole) to the upper
//! lip and the nose (none).
//!
//! Built so far: [`RigShape::ALL`]. Not built: funnel (the model reads
//! lips rolled in or a pucker in every ring of forward, parted lips tried,
//! 0.30 at most with jawOpen 0.63 beside it); frown and brow down were tried and
//! left out: the model reads a frown only with the corners some 20 mm
//! down, and reads a brow down of 0.7 on faces at rest (biden.jpg), so
//! neither reads its weight.
//!
//! The model reads the jaw's opening by its shape, not only its size: the
//! lower lip 12 mm down (jawOpen ≈ 0.31) reads 0.24 on biden.jpg and 0.27 on
//! obama3.jpg. Tried on those two (2026-12-21) and not taken: the mouth's
//! corners taking 0.5–0.65 of the rotation (free now, about 0.37) or drawn
//! 3–5 mm in at w = 1 raise that by 0.03 at most; only the corners pulled
//! some 8 mm in (a pucker of 0.3 beside the jaw, an O, not a dropped jaw)
//! reach 0.4.

use glam::{Mat3, Vec3};

use caric_geometry::{Harmonic, SolveError, harmonic};

use crate::face_topology::{CurveName, FaceTopology, NUM_BASE_VERTICES};

/// A shape of the rig, named as the MediaPipe blendshape it makes the face
/// show; left and right are the subject's own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RigShape {
    JawOpen,
    MouthSmileLeft,
    MouthSmileRight,
    EyeBlinkLeft,
    EyeBlinkRight,
    BrowInnerUp,
    MouthPucker,
    EyeWideLeft,
    EyeWideRight,
    BrowOuterUpLeft,
    BrowOuterUpRight,
    MouthStretchLeft,
    MouthStretchRight,
}

impl RigShape {
    pub const ALL: [RigShape; 13] = [
        RigShape::JawOpen,
        RigShape::MouthSmileLeft,
        RigShape::MouthSmileRight,
        RigShape::EyeBlinkLeft,
        RigShape::EyeBlinkRight,
        RigShape::BrowInnerUp,
        RigShape::MouthPucker,
        RigShape::EyeWideLeft,
        RigShape::EyeWideRight,
        RigShape::BrowOuterUpLeft,
        RigShape::BrowOuterUpRight,
        RigShape::MouthStretchLeft,
        RigShape::MouthStretchRight,
    ];

    /// How far the shape goes at weight `w` ∈ [−[`MAX_TAKE_OFF`], 1], as a multiple of its
    /// field (the jaw's: of [`JAW_ANGLE`]): `gain · w^power`, so that the
    /// blendshape model reads about `w` (its reading is far from linear in
    /// the displacement: a blink reads 0.45 with the lid a quarter closed).
    /// Measured on biden.jpg's fit (`tests/expression.rs`). A negative
    /// weight runs the shape backwards, taking off as much of it.
    fn amplitude(self, w: f32) -> f32 {
        let (gain, power) = match self {
            RigShape::JawOpen => (1.45, 1.0),
            RigShape::MouthSmileLeft | RigShape::MouthSmileRight => (1.4, 1.0),
            RigShape::EyeBlinkLeft | RigShape::EyeBlinkRight => (1.0, 1.7),
            RigShape::BrowInnerUp => (1.85, 0.61),
            RigShape::MouthPucker => (2.3, 0.67),
            RigShape::EyeWideLeft | RigShape::EyeWideRight => (2.8, 0.6),
            RigShape::BrowOuterUpLeft | RigShape::BrowOuterUpRight => (2.3, 0.48),
            RigShape::MouthStretchLeft | RigShape::MouthStretchRight => (1.5, 1.0),
        };
        let w = w.clamp(-MAX_TAKE_OFF, 1.0);
        gain * w.signum() * w.abs().powf(power)
    }

    /// The shape MediaPipe's blendshape `name` is, if the rig has it.
    pub fn from_name(name: &str) -> Option<RigShape> {
        RigShape::ALL.into_iter().find(|s| s.name() == name)
    }

    /// MediaPipe's name of the blendshape (one of the session format's
    /// [`caric_session::EXPRESSION_SHAPES`]).
    pub fn name(self) -> &'static str {
        match self {
            RigShape::JawOpen => "jawOpen",
            RigShape::MouthSmileLeft => "mouthSmileLeft",
            RigShape::MouthSmileRight => "mouthSmileRight",
            RigShape::EyeBlinkLeft => "eyeBlinkLeft",
            RigShape::EyeBlinkRight => "eyeBlinkRight",
            RigShape::BrowInnerUp => "browInnerUp",
            RigShape::MouthPucker => "mouthPucker",
            RigShape::EyeWideLeft => "eyeWideLeft",
            RigShape::EyeWideRight => "eyeWideRight",
            RigShape::BrowOuterUpLeft => "browOuterUpLeft",
            RigShape::BrowOuterUpRight => "browOuterUpRight",
            RigShape::MouthStretchLeft => "mouthStretchLeft",
            RigShape::MouthStretchRight => "mouthStretchRight",
        }
    }
}

// MediaPipe's face-mesh vertices the shapes are built from.
/// Mouth corners: the subject's right, left; outer then inner (a corner
/// moves as one, or the lips' outline folds over itself).
const MOUTH_CORNERS: [[usize; 2]; 2] = [[61, 78], [291, 308]];
/// The lips' upper and lower halves, outer then inner contour, corners out.
const UPPER_LIP: [usize; 18] = [
    185, 40, 39, 37, 0, 267, 269, 270, 409, 191, 80, 81, 82, 13, 312, 311, 310, 415,
];
const LOWER_LIP: [usize; 18] = [
    146, 91, 181, 84, 17, 314, 405, 321, 375, 95, 88, 178, 87, 14, 317, 402, 318, 324,
];
/// The cheeks' apples, right then left: a smile raises them.
const CHEEKS: [[usize; 3]; 2] = [[205, 50, 36], [425, 280, 266]];
/// The chin's lowest midline vertex.
const CHIN: usize = 152;
/// Under the nose, on the midline.
const SUBNASALE: usize = 2;
/// The face's outline at the ears, right and left: the jaw's hinge lies
/// behind them.
const EAR_LEVEL: [usize; 2] = [234, 454];
/// Eye contours, upper lid then lower lid, corner to corner (the corners
/// shared), per eye: the subject's right, left.
const UPPER_LID: [[usize; 9]; 2] = [
    [33, 246, 161, 160, 159, 158, 157, 173, 133],
    [263, 466, 388, 387, 386, 385, 384, 398, 362],
];
const LOWER_LID: [[usize; 9]; 2] = [
    [33, 7, 163, 144, 145, 153, 154, 155, 133],
    [263, 249, 390, 373, 374, 380, 381, 382, 362],
];
/// The inner ends of the brows (right then left), the innermost first.
const INNER_BROWS: [[usize; 4]; 2] = [[107, 55, 66, 65], [336, 285, 296, 295]];
/// The outer ends of the brows (right then left), the outermost first.
const OUTER_BROWS: [[usize; 4]; 2] = [[70, 46, 63, 53], [300, 276, 293, 283]];
/// The lips' middle, outer and inner, upper then lower.
const LIPS_MIDDLE: [usize; 4] = [0, 13, 14, 17];

/// How far below 0 a weight may go: a photo's expression can be stronger
/// than the rig's own at 1 (obama.jpg's smile takes about 1.1 to take off).
pub const MAX_TAKE_OFF: f32 = 1.5;

/// Sizes of the fields (mm, canonical; radians), before
/// [`RigShape::amplitude`]. The jaw's rotation.
const JAW_ANGLE: f32 = 0.3;
/// The hinge: this far behind the face's outline at the ears.
const HINGE_BEHIND_MM: f32 = 10.0;
/// A mouth corner's move: up, out and back (about 10 mm in all).
const SMILE_MM: Vec3 = Vec3::new(5.0, -7.5, 3.0);
/// A smile's rise of the cheek: up and a little forward.
const CHEEK_RISE_MM: Vec3 = Vec3::new(0.0, -3.0, -1.0);
/// Beyond this distance from a shape's handles the face stays.
const SMILE_REACH_MM: f32 = 30.0;
const BLINK_REACH_MM: f32 = 14.0;
const BROW_REACH_MM: f32 = 40.0;
/// The inner brows' rise.
const BROW_UP_MM: f32 = 7.0;
/// A pucker: the corners in towards the midline, the lips' middle forward.
const PUCKER_IN_MM: f32 = 8.0;
const PUCKER_FORWARD_MM: f32 = 5.0;
/// An upper lid raised off the eye.
const WIDE_MM: f32 = 3.0;
/// The outer brow's rise, and its share along [`OUTER_BROWS`] (the tip's
/// upper and lower edge, then the next pair's): a little less at the tip,
/// which lies by the temple's outline (which stays); each pair alike, so the
/// brow keeps its width.
const BROW_OUTER_UP_MM: f32 = 6.0;
const OUTER_BROW_PROFILE: [f32; 4] = [0.8, 0.8, 1.0, 1.0];
/// A mouth corner pulled sideways (out, a little down and back).
const STRETCH_MM: Vec3 = Vec3::new(6.0, 2.0, 2.0);

#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("the rig is built on the {NUM_BASE_VERTICES} base vertices, not {0}")]
    Vertices(usize),
    #[error("a vertex of the face is not finite")]
    NotFinite,
    #[error("building a shape's field: {0}")]
    Solve(#[from] SolveError),
}

/// The rig of one face.
#[derive(Debug, Clone)]
pub struct ExpressionRig {
    /// `#468×3`: the face the rig was built on (canonical mm).
    rest: Vec<Vec3>,
    /// Per vertex, the share of the jaw's rotation it takes, in [0, 1].
    jaw: Vec<f32>,
    /// The hinge: a point on the axis (which runs along x).
    hinge: Vec3,
    /// `#468×3` per linear shape, its displacement at weight 1 (mm).
    fields: Vec<(RigShape, Vec<Vec3>)>,
}

impl ExpressionRig {
    /// The rig of the face whose base vertices are `canon: #468×3`
    /// (canonical mm), on `topology`'s base mesh.
    pub fn new(topology: &FaceTopology, canon: &[Vec3]) -> Result<Self, RigError> {
        if canon.len() != NUM_BASE_VERTICES {
            return Err(RigError::Vertices(canon.len()));
        }
        if !canon.iter().all(|p| p.is_finite()) {
            return Err(RigError::NotFinite);
        }
        let vtx2xyz: Vec<[f64; 3]> = canon.iter().map(|p| p.as_dvec3().to_array()).collect();
        let tri = &topology.base.tri2vtx;
        let solve = |known: &[(usize, Vec3)], k: Harmonic| -> Result<Vec<Vec3>, RigError> {
            let (ids, values): (Vec<usize>, Vec<[f64; 3]>) =
                known.iter().map(|&(v, d)| (v, d.as_dvec3().to_array())).unzip();
            Ok(harmonic(&vtx2xyz, tri, &ids, &values, k)?
                .iter()
                .map(|d| Vec3::new(d[0] as f32, d[1] as f32, d[2] as f32))
                .collect())
        };
        // The handles, and every vertex beyond `reach` of them fixed.
        let field_k = |handles: Vec<(usize, Vec3)>, still: &[usize], reach: f32, k: Harmonic| {
            let mut known = handles.clone();
            for v in 0..canon.len() {
                let far = handles.iter().all(|&(h, _)| canon[v].distance(canon[h]) > reach);
                if (far || still.contains(&v)) && !handles.iter().any(|&(h, _)| h == v) {
                    known.push((v, Vec3::ZERO));
                }
            }
            solve(&known, k)
        };
        let field = |handles, still: &[usize], reach| field_k(handles, still, reach, Harmonic::K1);

        // The jaw: all of the rotation below the mouth, none above it.
        let (mouth_y, chin_y) = (
            canon[MOUTH_CORNERS[0][0]].y.max(canon[MOUTH_CORNERS[1][0]].y),
            canon[CHIN].y,
        );
        let mut jaw_known: Vec<(usize, Vec3)> = Vec::new();
        for v in 0..canon.len() {
            let y = canon[v].y;
            if LOWER_LIP.contains(&v) || y > chin_y - 0.35 * (chin_y - mouth_y) {
                jaw_known.push((v, Vec3::ONE));
            } else if UPPER_LIP.contains(&v) || y < canon[SUBNASALE].y {
                jaw_known.push((v, Vec3::ZERO));
            }
        }
        let jaw = solve(&jaw_known, Harmonic::K1)?
            .iter()
            .map(|w| w.x.clamp(0.0, 1.0))
            .collect();
        let ears = EAR_LEVEL.map(|v| canon[v]);
        let hinge = Vec3::new(
            0.0,
            0.5 * (ears[0].y + ears[1].y),
            0.5 * (ears[0].z + ears[1].z) + HINGE_BEHIND_MM,
        );

        let mut fields = Vec::new();
        // Out is away from the midline: −x on the subject's right (side 0).
        let outward = |side: usize, d: Vec3| d * Vec3::new(if side == 0 { -1.0 } else { 1.0 }, 1.0, 1.0);
        // What a corner's shape leaves where it is: the other corner, and
        // the eye on its side (a squint is a shape of its own).
        let mouth_still = |side: usize| -> Vec<usize> {
            MOUTH_CORNERS[1 - side]
                .iter()
                .chain(UPPER_LID[side].iter())
                .chain(LOWER_LID[side].iter())
                .copied()
                .collect()
        };
        for (side, shape) in [(0, RigShape::MouthSmileRight), (1, RigShape::MouthSmileLeft)] {
            let d = outward(side, SMILE_MM);
            // The corner pulled up and out, and the cheek it pulls on raised.
            let handles = MOUTH_CORNERS[side]
                .iter()
                .map(|&c| (c, d))
                .chain(CHEEKS[side].iter().map(|&c| (c, CHEEK_RISE_MM)))
                .collect();
            fields.push((shape, field(handles, &mouth_still(side), SMILE_REACH_MM)?));
        }
        for (side, shape) in [(0, RigShape::EyeBlinkRight), (1, RigShape::EyeBlinkLeft)] {
            // Each upper-lid vertex onto its lower-lid partner; the corners
            // and the lower lid stay.
            let handles: Vec<(usize, Vec3)> = UPPER_LID[side]
                .iter()
                .zip(&LOWER_LID[side])
                .map(|(&u, &l)| (u, canon[l] - canon[u]))
                .collect();
            fields.push((shape, field(handles, &LOWER_LID[side], BLINK_REACH_MM)?));
        }
        let brows: Vec<(usize, Vec3)> = INNER_BROWS
            .iter()
            .flat_map(|b| {
                b.iter()
                    .enumerate()
                    .map(|(k, &v)| (v, Vec3::new(0.0, -BROW_UP_MM * (1.0 - 0.2 * k as f32), 0.0)))
            })
            .collect();
        let eyes: Vec<usize> = UPPER_LID.iter().chain(&LOWER_LID).flatten().copied().collect();
        // The brows smoothly (k = 2): a brow raised by a few handles is a
        // tent with k = 1, a crease in the forehead at each. Their reach
        // takes in the temples, whose outline stays: the skin moves, not
        // the head.
        let outline = &topology.base.curve(CurveName::Silhouette).vertices;
        let brow_still: Vec<usize> = eyes.iter().chain(outline).copied().collect();
        fields.push((
            RigShape::BrowInnerUp,
            field_k(brows, &brow_still, BROW_REACH_MM, Harmonic::K2)?,
        ));
        let pucker: Vec<(usize, Vec3)> = MOUTH_CORNERS
            .iter()
            .enumerate()
            .flat_map(|(side, cs)| {
                let inward = Vec3::new(
                    if side == 0 { PUCKER_IN_MM } else { -PUCKER_IN_MM },
                    0.0,
                    -0.5 * PUCKER_FORWARD_MM,
                );
                cs.iter().map(move |&c| (c, inward))
            })
            .chain(
                LIPS_MIDDLE
                    .iter()
                    .map(|&v| (v, Vec3::new(0.0, 0.0, -PUCKER_FORWARD_MM))),
            )
            .collect();
        fields.push((RigShape::MouthPucker, field(pucker, &[], SMILE_REACH_MM)?));
        for (side, shape) in [(0, RigShape::EyeWideRight), (1, RigShape::EyeWideLeft)] {
            // The upper lid up off the eye, its corners and the lower lid kept.
            let lid = &UPPER_LID[side][1..UPPER_LID[side].len() - 1];
            let handles = lid.iter().map(|&u| (u, Vec3::new(0.0, -WIDE_MM, 0.0))).collect();
            fields.push((shape, field(handles, &LOWER_LID[side], BLINK_REACH_MM)?));
        }
        for (side, shape) in [(0, RigShape::BrowOuterUpRight), (1, RigShape::BrowOuterUpLeft)] {
            // The outer half of the brow up, most at its end; the eye and
            // the inner brow stay.
            let handles = OUTER_BROWS[side]
                .iter()
                .enumerate()
                .map(|(k, &v)| (v, Vec3::new(0.0, -BROW_OUTER_UP_MM * OUTER_BROW_PROFILE[k], 0.0)))
                .collect();
            let still: Vec<usize> = brow_still.iter().chain(INNER_BROWS[side].iter()).copied().collect();
            fields.push((shape, field_k(handles, &still, BROW_REACH_MM, Harmonic::K2)?));
        }
        for (side, shape) in [(0, RigShape::MouthStretchRight), (1, RigShape::MouthStretchLeft)] {
            // The corner pulled out along the mouth's line.
            let d = outward(side, STRETCH_MM);
            let handles = MOUTH_CORNERS[side].iter().map(|&c| (c, d)).collect();
            fields.push((shape, field(handles, &mouth_still(side), SMILE_REACH_MM)?));
        }
        Ok(Self {
            rest: canon.to_vec(),
            jaw,
            hinge,
            fields,
        })
    }

    /// The face the rig was built on with the shapes `weights` applied
    /// (each weight in [−[`MAX_TAKE_OFF`], 1], as the blendshape's score;
    /// clamped): the
    /// linear shapes added, then the jaw turned (the jaw's weights add up).
    /// `#468×3`, canonical mm.
    pub fn apply(&self, weights: &[(RigShape, f32)]) -> Vec<Vec3> {
        let mut out = self.rest.clone();
        let mut angle = 0.0;
        for &(shape, w) in weights {
            let a = shape.amplitude(w);
            if shape == RigShape::JawOpen {
                angle += JAW_ANGLE * a;
                continue;
            }
            if let Some((_, d)) = self.fields.iter().find(|(s, _)| *s == shape) {
                for (p, d) in out.iter_mut().zip(d) {
                    *p += a * *d;
                }
            }
        }
        // Opening swings the chin down (+y) and back (+z) about the hinge;
        // what takes none of it stays exactly.
        for (p, &share) in out.iter_mut().zip(&self.jaw).filter(|(_, s)| angle * **s != 0.0) {
            let turn = Mat3::from_rotation_x(angle * share);
            *p = self.hinge + turn * (*p - self.hinge);
        }
        out
    }

    /// [`ExpressionRig::apply`]'s move of each vertex, `#468×3` mm.
    pub fn displacement(&self, weights: &[(RigShape, f32)]) -> Vec<Vec3> {
        self.apply(weights)
            .iter()
            .zip(&self.rest)
            .map(|(p, r)| *p - *r)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rig_s_shapes_are_the_session_format_s_expression_shapes() {
        let names: Vec<&str> = RigShape::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names, caric_session::EXPRESSION_SHAPES);
        for name in caric_session::EXPRESSION_SHAPES {
            assert_eq!(RigShape::from_name(name).map(RigShape::name), Some(name));
        }
        assert_eq!(RigShape::from_name("tongueOut"), None);
    }
}
