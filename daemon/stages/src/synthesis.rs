//! Caricature photo synthesis (§5–6.1): M, M_c and the photo → I_c, through
//! render → detailEnhance → 3dWarping → bgFusing → reShading. Each stage is
//! a function of earlier results; [`Synthesis`] keeps every intermediate
//! image so a person (or `carictl edit --stages`) can look at each step.
//!
//! What depends only on the photo and M (the warp's factorization) is built
//! once, in [`PhotoSynthesis::new`], and serves every synthesis of the photo.

use caric_session::Stage;
use std::ops::ControlFlow;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use caric_geometry::polyline2::signed_area;
use caric_geometry::{SolveError, per_vertex_normals};
use caric_imaging::{Plane, Rect, fill_holes, polygon_coverage};
use glam::Vec3;

use crate::bg_fusing::{Fused, FusingError, FusingParams, bg_fusing, blend_outline};
use crate::detail_enhance::{DetailEnhanceError, DetailNet};
use crate::face_topology::{CurveName, FaceTopology};
use crate::re_shading::{ReShadingError, ReShadingParams, Reshaded, re_shading};
use crate::render::{Rendered, render, unseen_fill};
use crate::shape_rec::FaceFrame;
use crate::warping_3d::{DeformedGrid, WarpError, WarpOptions, Warping3d};

/// The synthesis stages, in order, named as in the paper's Table 1 (render
/// is the first half of its detailEnhance row).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SynthesisStage {
    Render,
    DetailEnhance,
    Warping3d,
    BgFusing,
    ReShading,
}

impl SynthesisStage {
    pub const ALL: [SynthesisStage; 5] = [
        SynthesisStage::Render,
        SynthesisStage::DetailEnhance,
        SynthesisStage::Warping3d,
        SynthesisStage::BgFusing,
        SynthesisStage::ReShading,
    ];

    pub fn name(self) -> &'static str {
        Stage::from(self).name()
    }
}

impl From<SynthesisStage> for Stage {
    fn from(stage: SynthesisStage) -> Stage {
        match stage {
            SynthesisStage::Render => Stage::Render,
            SynthesisStage::DetailEnhance => Stage::DetailEnhance,
            SynthesisStage::Warping3d => Stage::Warping3d,
            SynthesisStage::BgFusing => Stage::BgFusing,
            SynthesisStage::ReShading => Stage::ReShading,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SynthesisError {
    #[error("the photo is {got:?} pixels, but the face was fitted to {expected:?}")]
    PhotoSize {
        got: (usize, usize),
        expected: (usize, usize),
    },
    #[error("{what} has {got} vertices, expected {expected}")]
    MeshLength {
        what: &'static str,
        got: usize,
        expected: usize,
    },
    #[error("the caricature covers no pixel of the photo")]
    NothingRendered,
    #[error("detailEnhance: {0}")]
    DetailEnhance(#[from] DetailEnhanceError),
    #[error("3dWarping: {0}")]
    Warping(#[from] WarpError),
    #[error("the fill of what the photo does not show of the face: {0}")]
    UnseenFill(#[from] SolveError),
    #[error("bgFusing: {0}")]
    Fusing(#[from] FusingError),
    #[error("reShading: {0}")]
    ReShading(#[from] ReShadingError),
    #[error("cancelled after {}", after.name())]
    Cancelled { after: SynthesisStage },
}

/// Hears of each synthesis stage as it ends, and may stop the synthesis
/// there (its client is gone). Any `FnMut(SynthesisStage, Duration)` is
/// one that never stops it.
pub trait Progress {
    fn stage_done(&mut self, stage: SynthesisStage, took: Duration) -> ControlFlow<()>;
}

impl<F: FnMut(SynthesisStage, Duration)> Progress for F {
    fn stage_done(&mut self, stage: SynthesisStage, took: Duration) -> ControlFlow<()> {
        self(stage, took);
        ControlFlow::Continue(())
    }
}

/// Every stage's result of one synthesis. The face's stages work in its
/// window of the photo (`window`): their planes are the window's size.
#[derive(Debug, Clone)]
pub struct Synthesis {
    pub window: Rect,
    /// I^t_c: M_c textured from the photo, and where it is seen from the front.
    pub textured: Rendered,
    /// Where I^t_c is valid: covered by a camera-facing part of M_c.
    pub face: Plane<bool>,
    /// I^f_c: `textured` with detailNet's residual.
    pub enhanced: Plane<[f32; 3]>,
    /// 3dWarping's displacement field: the grid M → M_c deformed.
    pub grid: DeformedGrid,
    /// I^b_c in the window: the photo warped as rigidly as possible by
    /// M → M_c, resampled through `grid` (the whole of it:
    /// [`Synthesis::warped_photo`]).
    pub warped: Plane<[f32; 3]>,
    /// The eyes and the mouth's interior on M_c: taken from I^b_c (their
    /// outline anti-aliased, [`blend_outline`]).
    pub keep_bg: Plane<bool>,
    /// I^c_c and the seam's foreground side.
    pub fused: Fused,
    /// The window's I_c, α and the photo's lighting.
    pub reshaded: Reshaded,
    /// I_c, the photo's size: I^b_c with the window's I_c in it. (The warp
    /// reaches beyond the window, so outside it this is I^b_c.)
    pub result: Plane<[f32; 3]>,
    /// Wall time per stage, in [`SynthesisStage::ALL`] order.
    pub timings: Vec<(SynthesisStage, Duration)>,
}

impl Synthesis {
    /// A window-sized plane of this synthesis in the photo's frame, `outside`
    /// elsewhere (for looking at the intermediate images).
    pub fn in_photo<T: Copy>(&self, part: &Plane<T>, outside: T) -> Plane<T> {
        let mut full = Plane::filled(self.result.width, self.result.height, outside);
        full.paste(self.window, part);
        full
    }

    /// I^b_c, the photo's size (the 3D-warping baseline): `result` with the
    /// window's I^b_c in it. Kept as the window alone, as every face stage
    /// is: a second photo-sized plane per synthesis costs a 6 MP photo
    /// tens of milliseconds in copying and page faults.
    pub fn warped_photo(&self) -> Plane<[f32; 3]> {
        let mut full = self.result.clone();
        full.paste(self.window, &self.warped);
        full
    }
}

/// The per-photo part of synthesis.
pub struct PhotoSynthesis {
    width: usize,
    height: usize,
    /// M, `#(V'+R)×3` photo pixels (the skirted mesh).
    m: Vec<[f32; 3]>,
    /// M's refined vertices as texture coordinates into the photo, `#V'×2`,
    /// their colour where the photo does not show them (`#V'×4`,
    /// [`unseen_fill`], made at the first synthesis: the preview, which
    /// builds this too, has no use for it) and their unit normals, `#V'×3`:
    /// they do not change with M_c.
    vtx2uv: Vec<[f32; 2]>,
    vtx2fill: OnceLock<Vec<[f32; 4]>>,
    m_normals: Vec<[f32; 3]>,
    frame: FaceFrame,
    warping: Warping3d,
    /// Per refined vertex: 1 on the nose and cheeks (the lighting fit's
    /// samples), else 0.
    shading_region: Vec<[f32; 1]>,
}

/// Radii (canonical mm) about the nose tip and the cheek centres of the
/// pixels the lighting is fitted on: skin of simple albedo and varied normals.
const NOSE_RADIUS_MM: f32 = 16.0;
const CHEEK_RADIUS_MM: f32 = 18.0;
/// Base vertices of the nose tip and the right and left cheek centres.
const NOSE_TIP: usize = 4;
const CHEEKS: [usize; 2] = [205, 425];

impl PhotoSynthesis {
    /// For a `width × height` photo and its fitted face M (`m: #(V'+R)×3`,
    /// the skirted mesh of shapeRec, with `frame`).
    pub fn new(
        topology: &FaceTopology,
        m: &[[f32; 3]],
        frame: FaceFrame,
        width: usize,
        height: usize,
    ) -> Result<Self, SynthesisError> {
        let expected = topology.num_skirted_vertices();
        if m.len() != expected {
            return Err(SynthesisError::MeshLength {
                what: "M",
                got: m.len(),
                expected,
            });
        }
        let nv = topology.refined.num_vertices();
        let anchors: Vec<usize> = (nv..expected).collect();
        let warping = Warping3d::new(
            width,
            height,
            m,
            &topology.skirted_tri2vtx(),
            &anchors,
            &WarpOptions::default(),
        )?;
        let canon: Vec<Vec3> = m[..nv].iter().map(|&p| frame.to_canonical(Vec3::from(p))).collect();
        let shading_region = canon
            .iter()
            .map(|p| {
                let near = |v: usize, r: f32| p.distance(canon[v]) < r;
                [f32::from(u8::from(
                    near(NOSE_TIP, NOSE_RADIUS_MM) || CHEEKS.iter().any(|&c| near(c, CHEEK_RADIUS_MM)),
                ))]
            })
            .collect();
        let vtx2uv = m[..nv].iter().map(|p| [p[0], p[1]]).collect();
        let m_normals = per_vertex_normals(&m[..nv], &topology.refined.tri2vtx);
        Ok(Self {
            width,
            height,
            m: m.to_vec(),
            vtx2uv,
            vtx2fill: OnceLock::new(),
            m_normals,
            frame,
            warping,
            shading_region,
        })
    }

    pub fn frame(&self) -> &FaceFrame {
        &self.frame
    }

    /// I^b_c alone: the 3D-Warping baseline, and the interactive preview.
    pub fn warping(&self) -> &Warping3d {
        &self.warping
    }

    /// Synthesizes I_c for `mc: #(V'+R)×3` (M_c, photo pixels) from `photo`
    /// (the one given to [`PhotoSynthesis::new`]: the fill of its unseen
    /// surface came from it), telling `progress` after each stage (which may
    /// cancel the rest).
    pub fn synthesize(
        &self,
        topology: &FaceTopology,
        photo: &Plane<[f32; 3]>,
        mc: &[[f32; 3]],
        detailnet: &DetailNet,
        mut progress: impl Progress,
    ) -> Result<Synthesis, SynthesisError> {
        if (photo.width, photo.height) != (self.width, self.height) {
            return Err(SynthesisError::PhotoSize {
                got: (photo.width, photo.height),
                expected: (self.width, self.height),
            });
        }
        if mc.len() != self.m.len() {
            return Err(SynthesisError::MeshLength {
                what: "M_c",
                got: mc.len(),
                expected: self.m.len(),
            });
        }
        let nv = topology.refined.num_vertices();
        let tri = &topology.refined.tri2vtx;
        let mut timings = Vec::with_capacity(SynthesisStage::ALL.len());
        let mut timed = |stage: SynthesisStage, start: Instant| {
            let d = start.elapsed();
            timings.push((stage, d));
            match progress.stage_done(stage, d) {
                ControlFlow::Continue(()) => Ok(()),
                ControlFlow::Break(()) => Err(SynthesisError::Cancelled { after: stage }),
            }
        };

        let t = Instant::now();
        // Everything but the warp works in the face's window: the pixels M or
        // M_c cover, grown by a quarter for the seam's band.
        let window = Rect::around(
            self.m[..nv].iter().chain(&mc[..nv]).map(|p| [p[0], p[1]]),
            0.25,
            2.0,
            self.width,
            self.height,
        )
        .ok_or(SynthesisError::NothingRendered)?;
        let (w, h) = (window.width(), window.height());
        let mc_w: Vec<[f32; 3]> = mc[..nv]
            .iter()
            .map(|p| [p[0] - window.x0 as f32, p[1] - window.y0 as f32, p[2]])
            .collect();
        // The texture is the whole photo, read at M's own pixels; M's own
        // surface hidden from the photo (a nose's underside) shows its
        // occluder's pixels there, so an edit that uncovers it shows a fill.
        let fill = match self.vtx2fill.get() {
            Some(fill) => fill,
            None => {
                let seen = &self.warping.seen()[..nv];
                let fill = unseen_fill(photo, &self.vtx2uv, &self.m[..nv], tri, seen)?;
                self.vtx2fill.get_or_init(|| fill)
            }
        };
        let textured = render(photo, &self.vtx2uv, Some(fill), &mc_w, tri, w, h);
        let n_c = textured.normals(&mc_w, tri);
        let n = textured.interpolate_normals(&self.m_normals, tri);
        // Where M_c turns away from the camera along its outline the texture
        // is smeared: the warped photo is better there. Inside the face (the
        // sides of a grown nose) the warped photo shows the old shape, so
        // steep parts that do not reach the outline stay the render's.
        let facing = Plane::from_vec(
            w,
            h,
            textured
                .mask
                .data
                .iter()
                .zip(&n_c.data)
                .map(|(&m, n)| m && n[2] < -0.1)
                .collect(),
        );
        let face = Plane::from_vec(
            w,
            h,
            fill_holes(&facing)
                .data
                .iter()
                .zip(&textured.mask.data)
                .map(|(&f, &m)| f && m)
                .collect(),
        );
        if !face.data.iter().any(|&b| b) {
            return Err(SynthesisError::NothingRendered);
        }
        let region = textured
            .coverage
            .interpolate_map(tri, &self.shading_region, |r| r[0] > 0.5, false);
        timed(SynthesisStage::Render, t)?;

        let t = Instant::now();
        let enhanced = detailnet.enhance(&textured.color, &face)?;
        timed(SynthesisStage::DetailEnhance, t)?;

        let t = Instant::now();
        let grid = self.warping.deform(mc)?;
        // The whole photo warped (the warp reaches beyond the window), and
        // its window for the face's stages.
        let warped_photo = grid.resample(photo, photo.width, photo.height);
        let warped = warped_photo.crop(window);
        timed(SynthesisStage::Warping3d, t)?;

        let t = Instant::now();
        let cover = openings(topology, &mc_w, w, h);
        let keep_bg = cover.map(|&c| c >= 0.5);
        let mut fused = bg_fusing(&enhanced, &face, &warped, &keep_bg, &FusingParams::default())?;
        blend_outline(&mut fused.image, &warped, &cover);
        timed(SynthesisStage::BgFusing, t)?;

        let t = Instant::now();
        let in_face = Plane::from_vec(
            w,
            h,
            face.data
                .iter()
                .zip(&fused.foreground.data)
                .map(|(&a, &b)| a && b)
                .collect(),
        );
        // The lighting is fitted on I^t_c with M's normals: each of its pixels
        // shows, in the photo's own light, the surface point whose normal n is.
        let reshaded = re_shading(
            &fused.image,
            &region,
            &n,
            &n_c,
            &in_face,
            &textured.color,
            &ReShadingParams::default(),
        )?;
        let mut result = warped_photo;
        result.paste(window, &reshaded.image);
        timed(SynthesisStage::ReShading, t)?;

        Ok(Synthesis {
            window,
            textured,
            face,
            enhanced,
            grid,
            warped,
            keep_bg,
            fused,
            reshaded,
            result,
            timings,
        })
    }
}

/// How far the openings reach past M_c's eye and inner-lip contours, in
/// pixels: the render's pixels along a contour read the photo across its
/// own edge (the fit is a pixel or so off it), a light rim of teeth or eye
/// white drawn along the lip or lid; the warped photo is the truer there.
const OPENING_MARGIN_PX: f32 = 1.0;

/// The eyes and the mouth's interior of `mc` (`#V×3`, the refined vertices
/// first): each pixel's share inside its eye contours and inner lips, each
/// grown by [`OPENING_MARGIN_PX`].
fn openings(topology: &FaceTopology, mc: &[[f32; 3]], width: usize, height: usize) -> Plane<f32> {
    let mut cover = Plane::filled(width, height, 0.0f32);
    for name in [CurveName::RightEye, CurveName::LeftEye, CurveName::LipsInner] {
        let pts: Vec<[f32; 2]> = topology
            .refined
            .curve(name)
            .vertices
            .iter()
            .map(|&v| [mc[v][0], mc[v][1]])
            .collect();
        let pts = grown(&pts, OPENING_MARGIN_PX);
        for (o, &c) in cover.data.iter_mut().zip(&polygon_coverage(width, height, &pts).data) {
            *o = o.max(c);
        }
    }
    cover
}

/// The closed polygon `pts` (`#P×2`) with each point moved `d` outwards,
/// along the mean of its two edges' normals (away from the centroid where
/// they cancel: a closed mouth's corners, where its two lines meet).
fn grown(pts: &[[f32; 2]], d: f32) -> Vec<[f32; 2]> {
    let n = pts.len();
    if n < 3 {
        return pts.to_vec();
    }
    let centre = pts
        .iter()
        .fold([0.0f32; 2], |a, p| [a[0] + p[0], a[1] + p[1]])
        .map(|c| c / n as f32);
    let unit = |v: [f32; 2]| {
        let len = v[0].hypot(v[1]);
        (len > 1e-6).then(|| [v[0] / len, v[1] / len])
    };
    // (Δy, −Δx) points out of a loop of positive signed area.
    let out = if signed_area(pts) < 0.0 { -1.0 } else { 1.0 };
    let normal = |a: [f32; 2], b: [f32; 2]| unit([out * (b[1] - a[1]), out * (a[0] - b[0])]).unwrap_or([0.0; 2]);
    (0..n)
        .map(|i| {
            let (prev, here, next) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
            let (a, b) = (normal(prev, here), normal(here, next));
            let m = unit([a[0] + b[0], a[1] + b[1]])
                .or_else(|| unit([here[0] - centre[0], here[1] - centre[1]]))
                .unwrap_or([0.0; 2]);
            [here[0] + d * m[0], here[1] + d * m[1]]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::grown;
    use caric_geometry::polyline2::signed_area;

    fn area(pts: &[[f32; 2]]) -> f32 {
        0.5 * signed_area(pts).abs()
    }

    #[test]
    fn a_loop_grows_outwards_whichever_way_it_runs() {
        // A 10-px square, with a point in the middle of each side.
        let square = [
            [0.0, 0.0],
            [5.0, 0.0],
            [10.0, 0.0],
            [10.0, 5.0],
            [10.0, 10.0],
            [5.0, 10.0],
            [0.0, 10.0],
            [0.0, 5.0],
        ];
        let mut reversed = square;
        reversed.reverse();
        for pts in [square, reversed] {
            let g = grown(&pts, 1.0);
            // Every point a pixel outside the square (the corners along
            // their diagonals).
            let outside = |p: &[f32; 2]| (-p[0]).max(-p[1]).max(p[0] - 10.0).max(p[1] - 10.0);
            assert!(g.iter().all(|p| (0.7..=1.0 + 1e-6).contains(&outside(p))), "{g:?}");
            assert!(area(&g) > area(&pts) + 35.0, "{} vs {}", area(&g), area(&pts));
        }
        // A closed mouth: the loop's two lines on one another open by the margin.
        let flat = [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [5.0, 0.0]];
        let g = grown(&flat, 1.0);
        assert!(g.iter().all(|p| p.iter().all(|c| c.is_finite())), "{g:?}");
        assert!((g[1][1] - g[3][1]).abs() > 1.9, "{g:?}");
    }
}
