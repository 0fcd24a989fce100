//! A drawing session on one fitted face: the interactive loop of §4 after
//! every event — sketch → caricInfer → caricRecon — keeping the last result
//! of each stage.
//!
//! caricRecon exaggerates the neutral face M⁰ and puts the expression back
//! ([`crate::caric_recon`]): the photo's, or as the sketch's mouth, eyes and
//! brows redraw it ([`FaceExpression::fit_drawn`]).
//!
//! caricInfer is caricNet or the naiveDeform baseline (λ = 1 everywhere, so
//! M^e_c = M0 and the handle deformation alone shapes M_c), chosen per
//! session. caricNet reads the current view's sketch: the drawn points where
//! drawn, the face's own curves elsewhere (never M_c's, which would feed its
//! own exaggeration back to it).
//! Each view's drawn points are handles: the front view's fix the photo x
//! and y of their vertices, then the side view's fix the face's own z and y;
//! every other curve vertex keeps its place. After each change both views'
//! curves are redrawn from the new M_c (what the user drew stays drawn).
//! On request, the session synthesizes the caricature photo of its M_c
//! ([`Session::synthesize`]) and keeps that result too.

use std::sync::Arc;
use std::time::Instant;

use caric_imaging::Plane;
use caric_session::{EarOutlines, Event, MAX_AUTO_STRENGTH, SessionScript, is_auto_strength};
use glam::Vec3;

use crate::average_face::AverageFace;
use crate::caric_infer::{CaricNet, CaricNetContext, Exaggeration, FaceCaricNet, SketchPoint};
use crate::caric_recon::{CaricRecon, CaricReconError, ExpressionTarget, Opening, Released, VertexTarget};
use crate::detail_enhance::DetailNet;
use crate::expression::face_expression::curve_normal;
use crate::expression::{
    BlendshapeNet, DrawnPoint, EXPRESSION_CURVES, FaceExpression, NeutralError, RigShape, RigWeights,
    on_the_lips_or_below,
};
use crate::face_topology::FaceTopology;
use crate::onnx::OnnxError;
use crate::shape_rec::{FaceChoice, FaceFit, choose_face};
use crate::sketch::{
    EditError, FeatureCurves, SideView, Sketch, SketchError, Stroke, StrokeError, View, front_curves, side_curves,
    view_curves, view_vertices,
};
use crate::synthesis::{PhotoSynthesis, Progress, Synthesis, SynthesisError};
use crate::warping_3d::{WarpField, scaled_region};

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("the stroke was drawn in the {stroke:?} view while the session shows the {current:?} view")]
    WrongView { stroke: View, current: View },
    #[error(transparent)]
    Stroke(#[from] StrokeError),
    #[error(transparent)]
    Edit(#[from] EditError),
    #[error(transparent)]
    Sketch(#[from] SketchError),
    #[error(transparent)]
    Recon(#[from] CaricReconError),
    #[error("caricInfer: {0}")]
    Infer(#[from] OnnxError),
    #[error("synthesis: {0}")]
    Synthesis(#[from] SynthesisError),
    #[error("an edit mark taken before the last exaggeration cannot be rewound to")]
    StaleMark,
    #[error("auto: strength {0} must be from 0 to {MAX_AUTO_STRENGTH}")]
    AutoStrength(f64),
    #[error("auto: {0}")]
    AverageFace(String),
    #[error("the photo's expression: {0}")]
    Expression(#[from] NeutralError),
    #[error("expression: {shape} {score} must be from 0 to 1")]
    ExpressionScore { shape: &'static str, score: f32 },
}

/// Where a session's λ will come from, before its face is chosen.
pub enum Infer {
    /// λ = 1 everywhere: handle deformation alone (naiveDeform).
    Naive,
    /// caricNet, set up for the face once chosen.
    CaricNet(CaricNet, Arc<CaricNetContext>),
}

/// Why a session did not open on the face asked for.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error("no face found in the photo")]
    NoFace,
    #[error("face {index} was asked for, but the photo has {count} face(s)")]
    NoSuchFace { index: usize, count: usize },
    #[error("none of the photo's {count} face(s) overlaps the box {bbox:?}")]
    NoFaceAtBox { bbox: [f32; 4], count: usize },
    #[error(transparent)]
    Session(#[from] SessionError),
}

/// What a tablet sends.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionEvent {
    Stroke {
        view: View,
        stroke: Stroke,
    },
    SwitchView(View),
    Undo,
    Redo,
    /// "auto" ([`Session::auto_curves`]): both views' curves drawn where
    /// the face's difference from the average face, `strength` times over,
    /// puts them (points drawn or erased stay, and a feature drawn in the
    /// front view is not drawn in the side view); one undo step. `strength` in 0..=[`MAX_AUTO_STRENGTH`].
    Auto {
        strength: f64,
    },
    /// The expression set shape by shape, each the blendshape model's score
    /// wanted (0 to 1; shapes not named keep what earlier ones set; none:
    /// the photo's expression back); one undo step. The sketch's drawn lips
    /// and eyes change it further.
    Expression {
        scores: Vec<(RigShape, f32)>,
    },
}

impl SessionEvent {
    /// A recorded event as a tablet sends it; `None` for the events that
    /// are not sketch edits (a mouth, an ear, an exaggeration).
    pub fn from_recorded(event: &Event) -> Option<Self> {
        Some(match event {
            Event::Stroke(s) => SessionEvent::Stroke {
                view: s.view,
                stroke: Stroke {
                    tool: s.tool,
                    samples: s.samples.clone(),
                },
            },
            Event::View { view, .. } => SessionEvent::SwitchView(*view),
            Event::Undo { .. } => SessionEvent::Undo,
            Event::Redo { .. } => SessionEvent::Redo,
            Event::Auto { strength, .. } => SessionEvent::Auto { strength: *strength },
            // The names were checked as the script was read.
            Event::Expression { weights, .. } => SessionEvent::Expression {
                scores: weights
                    .iter()
                    .filter_map(|(name, &w)| RigShape::from_name(name).map(|s| (s, w as f32)))
                    .collect(),
            },
            Event::Mouth { .. } | Event::Ear { .. } | Event::Exaggerate { .. } => return None,
        })
    }
}

/// What replaying a script ([`Session::replay`]) leaves beside M_c: the
/// events refused, with their lines, and the refinements it chose last.
#[derive(Debug, Default)]
pub struct Replayed {
    pub refused: Vec<(usize, SessionError)>,
    /// The mouth fill the script chose last, if it chose one: a template's
    /// id, `"auto"`, or `""` for none (a `null` record).
    pub mouth: Option<String>,
    pub ear: Option<EarOutlines>,
}

/// A session's sketches at one moment ([`Session::mark`]).
#[derive(Debug, Clone)]
pub struct EditMark {
    front: Sketch,
    side: Sketch,
    view: View,
    done: Vec<Touched>,
    undone: Vec<Touched>,
    expression_scores: RigWeights,
    pending_sketch_ms: f64,
    exaggerations: u64,
}

/// Milliseconds each stage took for the last event.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    pub sketch_ms: f64,
    pub caric_infer_ms: f64,
    /// caricRecon's exaggeration and handle deformations.
    pub caric_recon_ms: f64,
    /// caricRecon's expression: the sketch's read, then its transfer.
    pub expression_ms: f64,
}

pub struct Session {
    topology: Arc<FaceTopology>,
    fit: FaceFit,
    recon: CaricRecon,
    front: Sketch,
    side: Sketch,
    view: View,
    /// Which views each undoable edit changed, oldest first, and the
    /// undone ones that redo can bring back.
    done: Vec<Touched>,
    undone: Vec<Touched>,
    exaggeration: Exaggeration,
    /// caricInfer's last result, `#V`.
    lambda: Vec<f64>,
    expression: FaceExpression,
    /// The scores expression edits set (shape, score), none: the photo's.
    expression_scores: RigWeights,
    /// `#V×3` photo px: M.
    photo_mesh: Vec<[f64; 3]>,
    /// caricRecon's intermediate results and what each was computed from, so
    /// an event re-runs only the solves whose inputs it changed: M^e_c (from
    /// λ and the expression's weights, with what those weights ask of the
    /// exaggeration), M^e_c after the front view's handles, and after the
    /// side view's.
    exaggerated: Vec<[f64; 3]>,
    exaggerated_from: Vec<f64>,
    exaggerated_released: Released,
    expression_weights: RigWeights,
    expression_target: Option<(RigWeights, ExpressionTarget)>,
    after_front: Vec<[f64; 3]>,
    front_targets: Vec<VertexTarget>,
    side_targets: Vec<VertexTarget>,
    /// caricRecon's last result, M_c, `#V×3` photo pixels.
    mesh: Vec<[f32; 3]>,
    timings: StageTimings,
    /// Sketch time of the edits since the last exaggeration.
    pending_sketch_ms: f64,
    /// Exaggerations so far, which an [`EditMark`] must not outlive.
    exaggerations: u64,
    /// The synthesis's per-photo part, made at the first synthesis, and the
    /// last synthesis with the M_c it was made for.
    photo_synthesis: Option<PhotoSynthesis>,
    synthesis: Option<(Vec<[f32; 3]>, Synthesis)>,
    /// The photo's part at the last preview's size, and which part.
    preview_base: Option<([f32; 4], Plane<[f32; 3]>)>,
    /// The average face, read at the first "auto".
    average: Option<AverageFace>,
}

/// The front curves the side view's profile runs through.
const PROFILE_CROSSES: [&str; 4] = ["silhouette", "nose", "lips_outer", "lips_inner"];

/// What one undoable edit changed: a view (a stroke), both (an auto), or
/// the expression's scores (holding the other scores, to swap back).
#[derive(Debug, Clone, PartialEq)]
enum Touched {
    One(View),
    Both,
    Expression(RigWeights),
}

impl Touched {
    fn views(&self) -> &'static [View] {
        match self {
            Touched::One(View::Front) => &[View::Front],
            Touched::One(View::Side) => &[View::Side],
            Touched::Both => &[View::Front, View::Side],
            Touched::Expression(_) => &[],
        }
    }
}

impl Session {
    /// Finds the neutral face (with `blendshapes`, the photo's expression
    /// taken off; without, M⁰ = M), factorizes the face's systems and draws
    /// its curves; `width×height` is the photo (and the side view's canvas).
    pub fn new(
        topology: Arc<FaceTopology>,
        fit: FaceFit,
        width: u32,
        height: u32,
        infer: Infer,
        blendshapes: Option<&BlendshapeNet>,
    ) -> Result<Self, SessionError> {
        let level = &topology.refined;
        let expression = FaceExpression::new(&topology, &fit, blendshapes)?;
        let mesh = fit.mesh.vtx2xyz.clone();
        let photo_mesh: Vec<[f64; 3]> = mesh.iter().map(|p| p.map(f64::from)).collect();
        let neutral32: Vec<[f32; 3]> = expression
            .face_at(&topology, &photo_mesh, expression.take_off())
            .iter()
            .map(|p| p.map(|c| c as f32))
            .collect();
        let recon = CaricRecon::new(
            &topology,
            &neutral32,
            &fit.frame,
            &view_vertices(level, View::Front),
            &view_vertices(level, View::Side),
        )?;
        // caricNet reads the neutral face, as it was trained.
        let exaggeration = match infer {
            Infer::Naive => Exaggeration::NaiveDeform,
            Infer::CaricNet(net, context) => Exaggeration::caricnet(net, context, &neutral32, fit.frame),
        };
        // λ = 1, the photo's expression and no handles: M⁰_c = M⁰, and every
        // later stage's result is M itself.
        let m0 = photo_mesh.clone();
        let (w, h) = (width as f32, height as f32);
        let front = Sketch::with_default_options(&front_curves(level, &mesh), w, h)?;
        let side = Sketch::with_default_options(&side_curves(level, &SideView { frame: fit.frame }, &mesh), w, h)?;
        let lambda = vec![1.0; recon.num_vertices()];
        Ok(Self {
            topology,
            fit,
            recon,
            front,
            side,
            view: View::Front,
            done: Vec::new(),
            undone: Vec::new(),
            exaggeration,
            exaggerated_from: lambda.clone(),
            exaggerated_released: Released::NONE,
            lambda,
            expression,
            expression_scores: Vec::new(),
            photo_mesh,
            exaggerated: m0.clone(),
            expression_weights: Vec::new(),
            expression_target: None,
            after_front: m0,
            front_targets: Vec::new(),
            side_targets: Vec::new(),
            mesh,
            timings: StageTimings::default(),
            pending_sketch_ms: 0.0,
            exaggerations: 0,
            photo_synthesis: None,
            synthesis: None,
            preview_base: None,
            average: None,
        })
    }

    /// A session on the face `choice` names among `fits` (shapeRec's for a
    /// `width×height` photo, largest first), λ from `infer`: how the daemon,
    /// `carictl edit` and the tests open a session on a photo. Also the
    /// chosen face's index.
    pub fn on_face(
        topology: Arc<FaceTopology>,
        mut fits: Vec<FaceFit>,
        choice: &FaceChoice,
        width: u32,
        height: u32,
        infer: Infer,
        blendshapes: Option<&BlendshapeNet>,
    ) -> Result<(Self, usize), OpenError> {
        let count = fits.len();
        if count == 0 {
            return Err(OpenError::NoFace);
        }
        let chosen = choose_face(&fits, choice).ok_or(match choice.bbox {
            Some(bbox) => OpenError::NoFaceAtBox { bbox, count },
            None => OpenError::NoSuchFace {
                index: choice.index,
                count,
            },
        })?;
        let fit = fits.swap_remove(chosen);
        Ok((Self::new(topology, fit, width, height, infer, blendshapes)?, chosen))
    }

    /// The caricature photo of the current M_c from `photo` (the one the face
    /// was fitted on), every stage's result kept; `progress` hears of each
    /// stage as it ends. A synthesis of an unchanged M_c is the last one.
    pub fn synthesize(
        &mut self,
        photo: &Plane<[f32; 3]>,
        detailnet: &DetailNet,
        progress: impl Progress,
    ) -> Result<&Synthesis, SessionError> {
        if self.synthesis.as_ref().is_none_or(|(mc, _)| *mc != self.mesh) {
            self.make_photo_synthesis(photo)?;
            let per_photo = self.photo_synthesis.as_ref().expect("made above");
            let result = per_photo.synthesize(&self.topology, photo, &self.mesh, detailnet, progress)?;
            self.synthesis = Some((self.mesh.clone(), result));
        }
        Ok(&self.synthesis.as_ref().expect("set above").1)
    }

    /// The interactive preview of the current M_c, the 3D-aware warp of the
    /// photo (3dWarping, factored once per photo): `photo` (the one the face
    /// was fitted on) warped by 3dWarping, its part `region` (`[x0, y0, x1,
    /// y1]` photo px, inside the photo; `None`: all of it) resampled at
    /// `width × height`, the size the client displays.
    pub fn preview(
        &mut self,
        photo: &Plane<[f32; 3]>,
        width: usize,
        height: usize,
        region: Option<[f32; 4]>,
    ) -> Result<Plane<[f32; 3]>, SessionError> {
        self.make_photo_synthesis(photo)?;
        let per_photo = self.photo_synthesis.as_ref().expect("made above");
        let region = region.unwrap_or([0.0, 0.0, photo.width as f32, photo.height as f32]);
        let scale = (width as f32 / (region[2] - region[0])).max(height as f32 / (region[3] - region[1]));
        let grid = per_photo
            .warping()
            .deform_for(&self.mesh, scale)
            .map_err(SynthesisError::from)?;
        // The photo's part at the preview's size is the same for every frame.
        if self
            .preview_base
            .as_ref()
            .is_none_or(|(r, b)| (*r, b.width, b.height) != (region, width, height))
        {
            self.preview_base = Some((region, scaled_region(photo, region, width, height)));
        }
        let base = self.preview_base.as_ref().expect("set above").1.clone();
        Ok(grid.resample_region_onto(photo, region, base))
    }

    /// The interactive preview's warp for a client that draws it: 3dWarping's
    /// field for the current M_c, before its smoothing (see [`WarpField`]).
    /// `photo` is the one the face was fitted on.
    pub fn preview_field(&mut self, photo: &Plane<[f32; 3]>) -> Result<WarpField, SessionError> {
        self.make_photo_synthesis(photo)?;
        let per_photo = self.photo_synthesis.as_ref().expect("made above");
        Ok(per_photo.warping().field(&self.mesh).map_err(SynthesisError::from)?)
    }

    /// Makes the synthesis's per-photo part at its first use.
    fn make_photo_synthesis(&mut self, photo: &Plane<[f32; 3]>) -> Result<(), SessionError> {
        if self.photo_synthesis.is_none() {
            let fit = &self.fit;
            self.photo_synthesis = Some(PhotoSynthesis::new(
                &self.topology,
                &fit.mesh.vtx2xyz,
                fit.frame,
                photo.width,
                photo.height,
            )?);
        }
        Ok(())
    }

    /// The last synthesis, if any (of the M_c of that time).
    pub fn last_synthesis(&self) -> Option<&Synthesis> {
        self.synthesis.as_ref().map(|(_, s)| s)
    }

    /// Applies `script`'s events as a tablet sent them, bringing M_c up to
    /// date where the script says (FORMAT.md, "Exaggerate"); a refused event
    /// changes nothing and the rest still apply, as in a live session.
    pub fn replay(&mut self, script: &SessionScript) -> Replayed {
        let mut out = Replayed::default();
        for (line, event, exaggerate) in script.steps() {
            let edited = match (event, SessionEvent::from_recorded(event)) {
                (_, Some(edit)) => self.edit(&edit),
                (Event::Mouth { template, .. }, None) => {
                    out.mouth = Some(template.clone().unwrap_or_default());
                    Ok(())
                }
                (Event::Ear { outlines, .. }, None) => {
                    out.ear.clone_from(outlines);
                    Ok(())
                }
                _ => Ok(()),
            };
            let result = edited.and_then(|()| {
                if exaggerate {
                    self.exaggerate().map(drop)
                } else {
                    Ok(())
                }
            });
            if let Err(e) = result {
                out.refused.push((line, e));
            }
        }
        out
    }

    /// Applies one event; a refused event changes nothing.
    pub fn apply(&mut self, event: &SessionEvent) -> Result<StageTimings, SessionError> {
        self.edit(event)?;
        self.exaggerate()
    }

    /// Applies one event to the sketches alone (a refused event changes
    /// nothing); [`Session::exaggerate`] brings M_c up to date. Several
    /// edits may go before one exaggeration (a client that drew faster than
    /// the pipeline: only the newest state is worth exaggerating).
    pub fn edit(&mut self, event: &SessionEvent) -> Result<(), SessionError> {
        let t = Instant::now();
        match event {
            SessionEvent::Stroke { view, stroke } => {
                if *view != self.view {
                    return Err(SessionError::WrongView {
                        stroke: *view,
                        current: self.view,
                    });
                }
                self.sketch_mut(*view).apply(stroke)?;
                self.done.push(Touched::One(*view));
                self.undone.clear();
            }
            SessionEvent::Auto { strength } => {
                let (front, mut side) = self.auto_curves(*strength)?;
                // A feature the user drew in the front view keeps its shape in
                // the side view too: its side curve is not drawn there, nor the
                // profile through it (the side's handles would move the drawn
                // front points' depth and height, and a turned face's photo
                // position with them).
                let mut mine: Vec<&str> = self
                    .front
                    .curves()
                    .into_iter()
                    .filter(|c| c.drawn.contains(&true) || c.erased.contains(&true))
                    .map(|c| c.key)
                    .collect();
                if mine.iter().any(|k| PROFILE_CROSSES.contains(k)) {
                    mine.push("profile");
                }
                side.curves.retain(|(key, _)| !mine.contains(key));
                // Both or neither: the side's is checked on a copy first.
                let mut side_sketch = self.side.clone();
                side_sketch.apply_drawn(&side)?;
                self.front.apply_drawn(&front)?;
                self.side = side_sketch;
                self.done.push(Touched::Both);
                self.undone.clear();
            }
            SessionEvent::Expression { scores } => {
                if let Some(&(shape, score)) = scores.iter().find(|(_, w)| !(0.0..=1.0).contains(w)) {
                    return Err(SessionError::ExpressionScore {
                        shape: shape.name(),
                        score,
                    });
                }
                let mut now = self.expression_scores.clone();
                if scores.is_empty() {
                    now.clear();
                }
                for &(shape, score) in scores {
                    now.retain(|(s, _)| *s != shape);
                    now.push((shape, score));
                }
                let before = std::mem::replace(&mut self.expression_scores, now);
                self.done.push(Touched::Expression(before));
                self.undone.clear();
            }
            SessionEvent::SwitchView(view) => self.view = *view,
            SessionEvent::Undo => {
                let touched = self.done.last().ok_or(EditError::NothingToUndo)?.clone();
                let back = self.take_back(touched, |s| s.undo().map(drop))?;
                self.done.pop();
                self.undone.push(back);
            }
            SessionEvent::Redo => {
                let touched = self.undone.last().ok_or(EditError::NothingToRedo)?.clone();
                let back = self.take_back(touched, |s| s.redo().map(drop))?;
                self.undone.pop();
                self.done.push(back);
            }
        }
        self.pending_sketch_ms += ms(t);
        Ok(())
    }

    /// Undoes (or redoes: `step`) what `touched` changed; what then takes
    /// it back the other way.
    fn take_back(
        &mut self,
        touched: Touched,
        step: impl Fn(&mut Sketch) -> Result<(), EditError>,
    ) -> Result<Touched, SessionError> {
        for &view in touched.views() {
            step(self.sketch_mut(view))?;
        }
        Ok(match touched {
            Touched::Expression(scores) => Touched::Expression(std::mem::replace(&mut self.expression_scores, scores)),
            other => other,
        })
    }

    /// What "auto" draws (Brennan's caricature generator, 1985): the fitted
    /// face M moved from the average face A by `strength` times the neutral
    /// face's difference, `M + s·(M⁰ − A)` in the face's own frame
    /// (canonical mm), back in the photo — the identity exaggerated, the
    /// photo's expression kept as it is; its curves in the front and the
    /// side view.
    pub fn auto_curves(&mut self, strength: f64) -> Result<(FeatureCurves, FeatureCurves), SessionError> {
        if !is_auto_strength(strength) {
            return Err(SessionError::AutoStrength(strength));
        }
        if self.average.is_none() {
            self.average = Some(AverageFace::bundled(&self.topology).map_err(SessionError::AverageFace)?);
        }
        let average = self.average.as_ref().expect("read above");
        let frame = self.fit.frame;
        let s = strength as f32;
        let neutral = self
            .expression
            .face_at(&self.topology, &self.photo_mesh, self.expression.take_off());
        let canonical = |p: [f64; 3]| frame.to_canonical(Vec3::from(p.map(|c| c as f32)));
        let auto: Vec<[f32; 3]> = average
            .refined
            .iter()
            .zip(self.photo_mesh.iter().zip(&neutral))
            .map(|(a, (m, m0))| {
                let (c, c0) = (canonical(*m), canonical(*m0));
                frame.to_photo(c + s * (c0 - Vec3::from(*a))).to_array()
            })
            .collect();
        let level = &self.topology.refined;
        Ok((
            front_curves(level, &auto),
            side_curves(level, &SideView { frame }, &auto),
        ))
    }

    /// The sketches as they are now, for [`Session::rewind`]: a client's
    /// edits applied but then refused (their journal failed) are taken back
    /// with it. Cheap: the sketches' undo history is shared, not copied.
    pub fn mark(&self) -> EditMark {
        EditMark {
            front: self.front.clone(),
            side: self.side.clone(),
            view: self.view,
            done: self.done.clone(),
            undone: self.undone.clone(),
            expression_scores: self.expression_scores.clone(),
            pending_sketch_ms: self.pending_sketch_ms,
            exaggerations: self.exaggerations,
        }
    }

    /// Puts the sketches back as they were at `mark`, which must have been
    /// taken since the last [`Session::exaggerate`] (an exaggeration rebases
    /// the sketches on the new M_c).
    pub fn rewind(&mut self, mark: EditMark) -> Result<(), SessionError> {
        if mark.exaggerations != self.exaggerations {
            return Err(SessionError::StaleMark);
        }
        self.front = mark.front;
        self.side = mark.side;
        self.view = mark.view;
        self.done = mark.done;
        self.undone = mark.undone;
        self.expression_scores = mark.expression_scores;
        self.pending_sketch_ms = mark.pending_sketch_ms;
        Ok(())
    }

    /// Re-runs caricInfer and caricRecon from the sketches as edited so far
    /// and redraws both views' curves from the new mesh; what it took, the
    /// edits' sketch time included.
    pub fn exaggerate(&mut self) -> Result<StageTimings, SessionError> {
        let sketch_ms = std::mem::take(&mut self.pending_sketch_ms);
        self.exaggerations += 1;
        self.update(sketch_ms)?;
        Ok(self.timings)
    }

    /// Re-runs caricInfer and caricRecon from the sketches and redraws both
    /// views' curves from the new mesh.
    fn update(&mut self, sketch_ms: f64) -> Result<(), SessionError> {
        // The expression first (§4.3: regressed from the sketch), so that
        // caricNet reads the sketch of the neutral face it was trained on:
        // the drawn points less the expression's move from M⁰, so a smile
        // drawn is not exaggerated as a wider mouth.
        let t = Instant::now();
        let weights = self.sketched_expression();
        let read_ms = ms(t);
        let t = Instant::now();
        if let Exaggeration::CaricNet(net) = &mut self.exaggeration {
            let expression_move = (weights.as_slice() != self.expression.take_off())
                .then(|| self.expression.from_neutral(&self.topology, &weights));
            let sketch = match self.view {
                View::Front => &self.front,
                View::Side => &self.side,
            };
            let points = caricnet_sketch(&self.topology, self.view, sketch, net, expression_move.as_deref());
            net.infer(self.view, &points, &mut self.lambda)?;
        }
        let caric_infer_ms = ms(t);
        let t = Instant::now();
        // Each solve runs only if its input changed; with no targets a
        // view's deformation is the identity.
        // An opening's seam is held unless the sketch edits that opening.
        let edited: Vec<&'static str> = [&self.front, &self.side]
            .iter()
            .flat_map(|sketch| sketch.curves())
            .filter(|c| c.drawn.contains(&true) || c.erased.contains(&true))
            .map(|c| c.key)
            .collect();
        let released = Released(Opening::ALL.map(|o| o.drawn_by().iter().any(|c| edited.contains(&c.key()))));
        let mut changed = self.lambda != self.exaggerated_from
            || weights != self.expression_weights
            || released != self.exaggerated_released;
        let mut target_ms = 0.0;
        if changed {
            self.exaggerated = if weights.as_slice() == self.expression.take_off() {
                self.recon.exaggerate_with(&self.lambda, released)?
            } else {
                let t = Instant::now();
                self.make_expression_target(&weights);
                target_ms = ms(t);
                let target = &self.expression_target.as_ref().expect("made above").1;
                self.recon.exaggerate_expressed(&self.lambda, target, released)?
            };
            self.exaggerated_from.clone_from(&self.lambda);
            self.exaggerated_released = released;
            self.expression_weights = weights;
        }
        let exaggerate_ms = ms(t) - target_ms;
        let expression_ms = read_ms + target_ms;
        let t = Instant::now();
        let front_targets = self.targets(View::Front);
        if changed || front_targets != self.front_targets {
            self.after_front = if front_targets.is_empty() {
                self.exaggerated.clone()
            } else {
                self.recon.deform(&self.exaggerated, View::Front, &front_targets)?
            };
            self.front_targets = front_targets;
            changed = true;
        }
        let side_targets = self.targets(View::Side);
        if changed || side_targets != self.side_targets {
            let mc = if side_targets.is_empty() {
                self.after_front.clone()
            } else {
                self.recon.deform(&self.after_front, View::Side, &side_targets)?
            };
            self.side_targets = side_targets;
            self.mesh = mc.iter().map(|p| p.map(|c| c as f32)).collect();
        }
        let caric_recon_ms = exaggerate_ms + ms(t);
        let level = &self.topology.refined;
        self.front.rebase(&front_curves(level, &self.mesh))?;
        self.side
            .rebase(&side_curves(level, &SideView { frame: self.fit.frame }, &self.mesh))?;
        self.timings = StageTimings {
            sketch_ms,
            caric_infer_ms,
            caric_recon_ms,
            expression_ms,
        };
        Ok(())
    }

    /// The expression's weights for the sketch as it is: the photo's, or
    /// what expression edits set, changed as the front view's drawn mouth,
    /// eyes and brows and the profile's lips and chin ask, from where the
    /// last M⁰_c with that expression has them
    /// (the face the user drew on; read before caricInfer, which then
    /// exaggerates what the expression does not explain).
    fn sketched_expression(&self) -> RigWeights {
        let start = self.expression.weights_for(&self.expression_scores);
        let mut drawn = self.drawn_points(View::Front, &EXPRESSION_CURVES);
        drawn.extend(
            self.drawn_points(View::Side, &["profile"])
                .into_iter()
                .filter(|d| on_the_lips_or_below(&self.fit, d.vtx)),
        );
        if drawn.is_empty() {
            return start;
        }
        // M^e_c at `start` as the rig moves it: the last M^e_c moved by the
        // rig from its weights to `start`'s.
        let (last, next) = (
            self.expression.displacement(&self.topology, &self.expression_weights),
            self.expression.displacement(&self.topology, &start),
        );
        let now: Vec<[f64; 3]> = (0..self.exaggerated.len())
            .map(|v| std::array::from_fn(|k| self.exaggerated[v][k] - last[v][k] + next[v][k]))
            .collect();
        self.expression.fit_drawn(&self.topology, &start, &drawn, &now)
    }

    /// What the expression `weights` ask of the exaggeration, made when
    /// they change.
    fn make_expression_target(&mut self, weights: &RigWeights) {
        if self.expression_target.as_ref().is_none_or(|(w, _)| w != weights) {
            let me = self.expression.face_at(&self.topology, &self.photo_mesh, weights);
            self.expression_target = Some((weights.clone(), self.recon.expression_target(&me)));
        }
    }

    /// The drawn points of `view`'s sketch, as targets on their vertices.
    fn targets(&self, view: View) -> Vec<VertexTarget> {
        self.drawn_points(view, &[])
            .into_iter()
            .map(|d| VertexTarget {
                vtx: d.vtx,
                target: d.target,
            })
            .collect()
    }

    /// The drawn points of `view`'s sketch on the curves `keys` (all of
    /// them if empty), on their vertices, with the curve's normal there.
    fn drawn_points(&self, view: View, keys: &[&str]) -> Vec<DrawnPoint> {
        let sketch = match view {
            View::Front => &self.front,
            View::Side => &self.side,
        };
        let mut out = Vec::new();
        for ((_, vc), sc) in view_curves(&self.topology.refined, view).iter().zip(sketch.curves()) {
            if !keys.is_empty() && !keys.contains(&sc.key) {
                continue;
            }
            for (i, &v) in vc.vertices.iter().enumerate() {
                if sc.drawn[i] && !sc.erased[i] {
                    out.push(DrawnPoint {
                        view,
                        vtx: v,
                        target: sc.points[i].map(f64::from),
                        normal: curve_normal(&sc.points, vc.closed, i),
                    });
                }
            }
        }
        out
    }

    fn sketch_mut(&mut self, view: View) -> &mut Sketch {
        match view {
            View::Front => &mut self.front,
            View::Side => &mut self.side,
        }
    }

    pub fn sketch(&self, view: View) -> &Sketch {
        match view {
            View::Front => &self.front,
            View::Side => &self.side,
        }
    }

    pub fn view(&self) -> View {
        self.view
    }

    pub fn fit(&self) -> &FaceFit {
        &self.fit
    }

    pub fn topology(&self) -> &Arc<FaceTopology> {
        &self.topology
    }

    /// M_c: the skirted, refined caricature mesh, `#V×3` photo pixels.
    pub fn mesh(&self) -> &[[f32; 3]] {
        &self.mesh
    }

    /// caricInfer's last λ, `#V`.
    pub fn lambda(&self) -> &[f64] {
        &self.lambda
    }

    /// The rig weights of M_c's expression (on the photo's face: none is
    /// the photo's own expression).
    pub fn expression(&self) -> &[(RigShape, f32)] {
        &self.expression_weights
    }

    /// The curves of M_c in `view`.
    pub fn curves(&self, view: View) -> FeatureCurves {
        match view {
            View::Front => front_curves(&self.topology.refined, &self.mesh),
            View::Side => side_curves(&self.topology.refined, &SideView { frame: self.fit.frame }, &self.mesh),
        }
    }

    pub fn timings(&self) -> StageTimings {
        self.timings
    }
}

/// caricNet's sketch of `view`: every kept point, drawn or the neutral
/// face's own; drawn points less `expression_move` (`#V×3` photo px) where
/// given.
fn caricnet_sketch(
    topology: &FaceTopology,
    view: View,
    sketch: &Sketch,
    net: &FaceCaricNet,
    expression_move: Option<&[[f64; 3]]>,
) -> Vec<SketchPoint> {
    let mut out = Vec::new();
    for ((_, vc), sc) in view_curves(&topology.refined, view).iter().zip(sketch.curves()) {
        for (i, &v) in vc.vertices.iter().enumerate() {
            if !sc.erased[i] {
                let at = match (sc.drawn[i], expression_move) {
                    (true, Some(d)) => {
                        let d = net.in_view(view, Vec3::from(d[v].map(|c| c as f32)));
                        [sc.points[i][0] - d[0], sc.points[i][1] - d[1]]
                    }
                    (true, None) => sc.points[i],
                    (false, _) => net.m0_point(view, v),
                };
                out.push(SketchPoint { vtx: v, at });
            }
        }
    }
    out
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
