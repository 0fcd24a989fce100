//! caricInfer (§4.2, Table 1): the sketch and the face, flattened into maps
//! over the face's UV domain ([`flatten`]), → a λ map (caricNet,
//! [`caricnet`]) → one λ per vertex.
//!
//! Where λ comes from is a choice per session ([`Exaggeration`]): caricNet,
//! or the naiveDeform baseline (λ = 1, so the handle deformation alone
//! shapes the caricature).

pub mod caricnet;
pub mod flatten;

use std::sync::Arc;

use glam::Vec3;

pub use caricnet::{CaricNet, FaceEncoding, FaceMaps};
pub use flatten::{Flattener, MAP_SIZE, SketchPoint};

use crate::average_face::AverageFace;
use crate::face_topology::FaceTopology;
use crate::onnx::OnnxError;
use crate::shape_rec::FaceFrame;
use crate::sketch::View;

/// What caricNet needs that does not depend on the photo, built once.
pub struct CaricNetContext {
    pub flattener: Arc<Flattener>,
    pub average: Arc<AverageFace>,
}

impl CaricNetContext {
    /// The flattening of `topology` and the bundled average face.
    pub fn bundled(topology: &FaceTopology) -> Result<Self, String> {
        Ok(Self {
            flattener: Arc::new(Flattener::new(topology)),
            average: Arc::new(AverageFace::bundled(topology)?),
        })
    }
}

/// Where λ comes from.
pub enum Exaggeration {
    /// λ = 1: handle deformation alone (the paper's naiveDeform).
    NaiveDeform,
    /// caricNet on this face.
    CaricNet(Box<FaceCaricNet>),
}

impl Exaggeration {
    /// caricNet on the neutral face `m0: #V×3` (photo px) seen in `frame`.
    pub fn caricnet(net: CaricNet, context: Arc<CaricNetContext>, m0: &[[f32; 3]], frame: FaceFrame) -> Self {
        Exaggeration::CaricNet(Box::new(FaceCaricNet::new(net, context, m0, frame)))
    }
}

/// caricNet on one fitted face: its own maps, flattened once per photo.
pub struct FaceCaricNet {
    net: CaricNet,
    context: Arc<CaricNetContext>,
    /// M0's refined vertices (photo pixels) and frame.
    m0: Vec<[f32; 3]>,
    frame: FaceFrame,
    /// L_d, L_m of M0.
    ld: Vec<[f32; 3]>,
    lm: Vec<[f32; 1]>,
}

/// The range λ is clamped to (the training set's, `caric-datagen`).
pub const LAMBDA_RANGE: (f64, f64) = (0.3, 3.0);

impl FaceCaricNet {
    /// `m0: #V×3`, the neutral face M⁰ (a skirted mesh's ring is ignored).
    pub fn new(net: CaricNet, context: Arc<CaricNetContext>, m0: &[[f32; 3]], frame: FaceFrame) -> Self {
        let n = context.flattener.num_vertices();
        let (ld, lm) = context.flattener.laplacian_maps(&m0[..n], &frame);
        Self {
            net,
            context,
            m0: m0[..n].to_vec(),
            frame,
            ld,
            lm,
        }
    }

    /// λ (`lambda: #V`, ring entries set to 1) for `points` drawn in `view`.
    pub fn infer(&mut self, view: View, points: &[SketchPoint], lambda: &mut [f64]) -> Result<(), OnnxError> {
        let flat = &self.context.flattener;
        let (sd, sm) = flat.sketch_maps(view, points, &self.m0, &self.frame, &self.context.average.refined);
        let map = self.net.predict(
            &sd,
            &sm,
            FaceMaps::Laplacian {
                ld: &self.ld,
                lm: &self.lm,
            },
            view,
        )?;
        let per_vertex = flat.sample(&map);
        lambda.fill(1.0);
        for (l, &v) in lambda.iter_mut().zip(&per_vertex) {
            *l = if v.is_finite() {
                f64::from(v).clamp(LAMBDA_RANGE.0, LAMBDA_RANGE.1)
            } else {
                1.0
            };
        }
        Ok(())
    }

    /// A move `d` (photo px) as `view`'s pixels see it.
    pub fn in_view(&self, view: View, d: Vec3) -> [f32; 2] {
        match view {
            View::Front => [d.x, d.y],
            View::Side => {
                let c = self.frame.rotation.transpose() * d;
                [c.z, c.y]
            }
        }
    }

    /// Where the neutral face's curve point `vtx` lies in `view`.
    pub fn m0_point(&self, view: View, vtx: usize) -> [f32; 2] {
        let p = self.m0[vtx];
        match view {
            View::Front => [p[0], p[1]],
            View::Side => crate::sketch::SideView { frame: self.frame }
                .project(Vec3::from(p))
                .to_array(),
        }
    }
}
