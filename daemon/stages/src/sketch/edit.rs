//! Erase-and-redraw editing of one view's feature curves (§4.1).
//!
//! A [`Sketch`] holds one view's curves (the photo, or the side view) as the
//! mesh projected them. Every curve point stands for one mesh vertex, so a
//! curve never gains or loses points: erasing marks points, drawing moves the
//! points of one erased gap onto the new stroke, and the points that are not
//! erased are the handle constraints of the later mesh deformation.
//!
//! Each point has a *model* position (the latest projection, see
//! [`Sketch::rebase`]) and, once a stroke has been drawn over it, a *drawn*
//! position that overrides it. Undo and redo work on whole strokes and only
//! touch the erased marks and the drawn positions, so they stay exact across a
//! rebase.

use caric_geometry::polyline2::{
    arc_fractions, bounding_box, cumulative_lengths, distance, distance_to_polyline, mean_curve_distance, point_at,
    polyline_length, signed_area,
};
use std::sync::Arc;

use super::curves::{FeatureCurves, Polyline};

pub use caric_session::{PenSample, Tool};

/// Pen down to pen up.
#[derive(Debug, Clone, PartialEq)]
pub struct Stroke {
    pub tool: Tool,
    pub samples: Vec<PenSample>,
}

/// Sizes in view pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SketchOptions {
    /// A point is erased when it lies this close to the eraser's path.
    pub eraser_radius: f32,
    /// A drawn stroke's ends must lie this close to the gap's kept neighbours.
    pub snap_distance: f32,
}

impl SketchOptions {
    /// Eraser radius as a fraction of the face's extent: about a third of an
    /// eye's height on a frontal face, so one pass takes a few points only.
    pub const ERASER_FRACTION: f32 = 0.025;
    /// Snap distance as a fraction of the face's extent: generous enough for a
    /// pen stroke started near the gap's end, small against the distance
    /// between two features, so a stroke does not snap to the wrong one.
    pub const SNAP_FRACTION: f32 = 0.08;

    /// Defaults scaled to the curves: the extent is the longer side of the
    /// silhouette's bounding box (of all curves' points where there is no
    /// silhouette, as in the side view). Floors of 1 px and 2 px keep tiny or
    /// degenerate curves usable.
    pub fn relative_to(curves: &FeatureCurves) -> Self {
        let points: Vec<[f32; 2]> = match curves.get("silhouette") {
            Some(s) => s.points.clone(),
            None => curves
                .curves
                .iter()
                .flat_map(|(_, c)| c.points.iter().copied())
                .collect(),
        };
        let extent = bounding_box(&points).map_or(0.0, |(lo, hi)| (hi[0] - lo[0]).max(hi[1] - lo[1]));
        let extent = if extent.is_finite() { extent } else { 0.0 };
        SketchOptions {
            eraser_radius: (extent * Self::ERASER_FRACTION).max(1.0),
            snap_distance: (extent * Self::SNAP_FRACTION).max(2.0),
        }
    }
}

/// Why a sketch could not be built or rebased.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SketchError {
    #[error("view size {width}×{height} must be finite and positive")]
    InvalidView { width: f32, height: f32 },
    #[error("eraser radius {eraser_radius} and snap distance {snap_distance} must be finite and positive")]
    InvalidOptions { eraser_radius: f32, snap_distance: f32 },
    #[error("curve {key:?} has no points")]
    EmptyCurve { key: &'static str },
    #[error("curve {key:?} appears twice")]
    DuplicateCurve { key: &'static str },
    #[error("curve {key:?} point {index} is not finite")]
    NonFinitePoint { key: &'static str, index: usize },
    #[error("curve {key:?} is missing from the new curves")]
    MissingCurve { key: &'static str },
    #[error("curve {key:?} is not in this sketch")]
    UnexpectedCurve { key: &'static str },
    #[error("curve {key:?} has {got} points, the sketch has {expected}: the points must stay one per mesh vertex")]
    PointCountChanged {
        key: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("curve {key:?} changed between open and closed")]
    ClosednessChanged { key: &'static str },
}

/// Why a stroke was refused. A refused stroke leaves the sketch unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StrokeError {
    #[error("a stroke needs at least two samples, got {got}")]
    TooFewSamples { got: usize },
    #[error("sample {index}: {field} is not finite")]
    NonFinite { index: usize, field: &'static str },
    #[error("sample {index}: pressure {pressure} is outside [0, 1]")]
    PressureOutOfRange { index: usize, pressure: f32 },
    #[error("sample {index}: ({x}, {y}) is outside the {width}×{height} view")]
    OutsideView {
        index: usize,
        x: f32,
        y: f32,
        width: f32,
        height: f32,
    },
    #[error("sample {index}: time {t_ms} ms is before the previous sample's {previous_ms} ms")]
    TimeBackwards { index: usize, t_ms: f64, previous_ms: f64 },
    #[error("the eraser erased nothing: no visible curve point within {radius} px of its path")]
    ErasedNothing { radius: f32 },
    #[error("nothing is erased: erase part of a curve before drawing its replacement")]
    NoGap,
    #[error(
        "no erased gap near the stroke: the nearest is {distance} px away, the snap distance is {snap_distance} px"
    )]
    NoGapNear { distance: f32, snap_distance: f32 },
    #[error("the drawn stroke has no length")]
    NoLength,
}

/// Why undo or redo did nothing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EditError {
    #[error("nothing to undo")]
    NothingToUndo,
    #[error("nothing to redo")]
    NothingToRedo,
}

/// The points of one curve that a stroke (or its undo or redo) changed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CurveChange {
    pub curve: &'static str,
    /// Ascending for an erase; in the gap's order along the curve for a draw
    /// (wrapping past the last index on a closed curve).
    pub indices: Vec<usize>,
}

/// What a stroke changed, for re-running exaggeration on those vertices.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Edit {
    pub tool: Tool,
    /// One entry per touched curve; a draw touches exactly one.
    pub changes: Vec<CurveChange>,
}

/// One curve as it stands: `points`, `erased` and `drawn` all have one entry
/// per mesh vertex of the curve. Erased points keep their last position.
#[derive(Debug, Clone, PartialEq)]
pub struct SketchCurve {
    pub key: &'static str,
    pub closed: bool,
    pub points: Vec<[f32; 2]>,
    pub erased: Vec<bool>,
    /// Whether the point's position comes from a drawn stroke.
    pub drawn: Vec<bool>,
}

impl SketchCurve {
    /// The visible parts, for display: the runs of kept points, each an open
    /// polyline, or the whole curve (closed if it is) when nothing is erased.
    pub fn segments(&self) -> Vec<Polyline> {
        let n = self.points.len();
        let Some(first_erased) = self.erased.iter().position(|&e| e) else {
            return vec![Polyline {
                closed: self.closed,
                points: self.points.clone(),
            }];
        };
        // A closed curve's run may wrap past the last index: start the walk
        // just after an erased point so every run ends inside it.
        let order: Vec<usize> = if self.closed {
            (1..=n).map(|j| (first_erased + j) % n).collect()
        } else {
            (0..n).collect()
        };
        let mut segments = Vec::new();
        let mut run = Vec::new();
        for i in order {
            if self.erased[i] {
                if !run.is_empty() {
                    segments.push(Polyline {
                        closed: false,
                        points: std::mem::take(&mut run),
                    });
                }
            } else {
                run.push(self.points[i]);
            }
        }
        if !run.is_empty() {
            segments.push(Polyline {
                closed: false,
                points: run,
            });
        }
        segments
    }
}

/// A positional constraint for handle-based deformation: the mesh vertex
/// behind `curve`'s point `index` should project to `target` (view pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Handle {
    pub curve: &'static str,
    pub index: usize,
    pub target: [f32; 2],
}

/// What undo and redo restore for one point.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PointState {
    erased: bool,
    drawn: Option<[f32; 2]>,
}

#[derive(Debug, Clone)]
struct CurveState {
    key: &'static str,
    closed: bool,
    model: Vec<[f32; 2]>,
    drawn: Vec<Option<[f32; 2]>>,
    erased: Vec<bool>,
}

impl CurveState {
    fn position(&self, i: usize) -> [f32; 2] {
        self.drawn[i].unwrap_or(self.model[i])
    }

    fn state(&self, i: usize) -> PointState {
        PointState {
            erased: self.erased[i],
            drawn: self.drawn[i],
        }
    }
}

/// A stroke's effect on one curve, both ways.
#[derive(Debug, Clone)]
struct Change {
    curve: usize,
    indices: Vec<usize>,
    before: Vec<PointState>,
    after: Vec<PointState>,
}

#[derive(Debug, Clone)]
struct Step {
    tool: Tool,
    changes: Vec<Change>,
}

/// Which side of a [`Step`]: as the points were before it (undo) or after it
/// (apply, redo).
#[derive(Debug, Clone, Copy)]
enum StepEnd {
    Before,
    After,
}

/// A maximal run of erased points of one curve, with the kept points just
/// before and after it (`None` past an open curve's end, or when the whole
/// curve is erased; both the same point when a closed curve keeps only one).
#[derive(Debug, Clone)]
struct Gap {
    curve: usize,
    run: Vec<usize>,
    before: Option<usize>,
    after: Option<usize>,
}

/// Gaps whose end distances differ by at most this (px) tie for a stroke.
const ENDS_TIE_PX: f32 = 0.5;

/// How well a stroke fits a gap.
#[derive(Debug, Clone, Copy)]
struct Fit {
    /// Ranks gaps: the sum of the end distances (a single distance for a gap
    /// with one neighbour, a mean curve distance for a fully erased curve).
    cost: f32,
    /// Compared with the snap distance: the worse end's distance.
    reach: f32,
    /// Whether the stroke runs against the gap's order; `None` where its
    /// ends cannot say (a loop's whole or all but one point), decided by
    /// [`Sketch::placement`] for the gap the stroke goes to.
    reversed: Option<bool>,
}

/// The erase-and-redraw state of one view. See the module docs.
#[derive(Debug, Clone)]
pub struct Sketch {
    width: f32,
    height: f32,
    options: SketchOptions,
    curves: Vec<CurveState>,
    /// Shared, so that a copy of the sketch (a session's mark to rewind to)
    /// costs its curves, not its history.
    undo: Vec<Arc<Step>>,
    redo: Vec<Arc<Step>>,
}

impl Sketch {
    /// A sketch of `curves` in a `width`×`height` pixel view, nothing erased.
    /// Curve points may lie outside the view (a face cut by the photo's edge);
    /// strokes may not.
    pub fn new(curves: &FeatureCurves, width: f32, height: f32, options: SketchOptions) -> Result<Self, SketchError> {
        if !(width.is_finite() && height.is_finite() && width > 0.0 && height > 0.0) {
            return Err(SketchError::InvalidView { width, height });
        }
        let SketchOptions {
            eraser_radius,
            snap_distance,
        } = options;
        if !(eraser_radius.is_finite() && snap_distance.is_finite() && eraser_radius > 0.0 && snap_distance > 0.0) {
            return Err(SketchError::InvalidOptions {
                eraser_radius,
                snap_distance,
            });
        }
        let mut states: Vec<CurveState> = Vec::with_capacity(curves.curves.len());
        for &(key, ref curve) in &curves.curves {
            if states.iter().any(|s| s.key == key) {
                return Err(SketchError::DuplicateCurve { key });
            }
            if curve.points.is_empty() {
                return Err(SketchError::EmptyCurve { key });
            }
            check_finite(key, &curve.points)?;
            let n = curve.points.len();
            states.push(CurveState {
                key,
                closed: curve.closed,
                model: curve.points.clone(),
                drawn: vec![None; n],
                erased: vec![false; n],
            });
        }
        Ok(Sketch {
            width,
            height,
            options,
            curves: states,
            undo: Vec::new(),
            redo: Vec::new(),
        })
    }

    /// [`Sketch::new`] with [`SketchOptions::relative_to`] the curves.
    pub fn with_default_options(curves: &FeatureCurves, width: f32, height: f32) -> Result<Self, SketchError> {
        Self::new(curves, width, height, SketchOptions::relative_to(curves))
    }

    pub fn options(&self) -> SketchOptions {
        self.options
    }

    /// The view's `(width, height)` in pixels.
    pub fn size(&self) -> (f32, f32) {
        (self.width, self.height)
    }

    /// Every curve as it stands, in the order the sketch was built with.
    pub fn curves(&self) -> Vec<SketchCurve> {
        self.curves
            .iter()
            .map(|c| SketchCurve {
                key: c.key,
                closed: c.closed,
                points: (0..c.model.len()).map(|i| c.position(i)).collect(),
                erased: c.erased.clone(),
                drawn: c.drawn.iter().map(Option::is_some).collect(),
            })
            .collect()
    }

    /// Whether some erased points still wait for a drawn replacement (§4.1:
    /// every erase asks for a draw).
    pub fn has_pending_gaps(&self) -> bool {
        self.curves.iter().any(|c| c.erased.contains(&true))
    }

    /// One constraint per non-erased point, curve by curve, in index order.
    /// Erased points that have not been redrawn constrain nothing.
    pub fn handles(&self) -> Vec<Handle> {
        self.curves
            .iter()
            .flat_map(|c| {
                (0..c.model.len()).filter(|&i| !c.erased[i]).map(move |i| Handle {
                    curve: c.key,
                    index: i,
                    target: c.position(i),
                })
            })
            .collect()
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Applies one stroke; on error nothing changes. A stroke that is applied
    /// becomes the latest undo step and clears the redo steps.
    pub fn apply(&mut self, stroke: &Stroke) -> Result<Edit, StrokeError> {
        self.validate(stroke)?;
        let path: Vec<[f32; 2]> = stroke.samples.iter().map(|s| [s.x, s.y]).collect();
        let step = match stroke.tool {
            Tool::Erase => self.plan_erase(&path)?,
            Tool::Draw => self.plan_draw(&path)?,
        };
        self.put(&step, StepEnd::After);
        let edit = self.edit_of(&step);
        self.undo.push(Arc::new(step));
        self.redo.clear();
        Ok(edit)
    }

    /// Draws every point of the curves `curves` names at its position there
    /// (same keys and point counts as this sketch's; others are ignored),
    /// except those the user drew or erased, which stay theirs, as one undo
    /// step like a stroke's: what "auto" proposes, which later strokes
    /// refine. On error nothing changes.
    pub fn apply_drawn(&mut self, curves: &FeatureCurves) -> Result<Edit, SketchError> {
        let mut changes = Vec::new();
        for (k, c) in self.curves.iter().enumerate() {
            let Some((_, new)) = curves.curves.iter().find(|(key, _)| *key == c.key) else {
                continue;
            };
            if new.points.len() != c.model.len() {
                return Err(SketchError::PointCountChanged {
                    key: c.key,
                    expected: c.model.len(),
                    got: new.points.len(),
                });
            }
            check_finite(c.key, &new.points)?;
            let indices: Vec<usize> = (0..c.model.len())
                .filter(|&i| c.drawn[i].is_none() && !c.erased[i])
                .collect();
            changes.push(Change {
                curve: k,
                before: vec![
                    PointState {
                        erased: false,
                        drawn: None,
                    };
                    indices.len()
                ],
                after: indices
                    .iter()
                    .map(|&i| PointState {
                        erased: false,
                        drawn: Some(new.points[i]),
                    })
                    .collect(),
                indices,
            });
        }
        let step = Step {
            tool: Tool::Draw,
            changes,
        };
        self.put(&step, StepEnd::After);
        let edit = self.edit_of(&step);
        self.undo.push(Arc::new(step));
        self.redo.clear();
        Ok(edit)
    }

    /// Takes back the latest stroke, returning what it changes back.
    pub fn undo(&mut self) -> Result<Edit, EditError> {
        let step = self.undo.pop().ok_or(EditError::NothingToUndo)?;
        self.put(&step, StepEnd::Before);
        let edit = self.edit_of(&step);
        self.redo.push(step);
        Ok(edit)
    }

    /// Re-applies the latest undone stroke as it was applied (a redone draw
    /// keeps its positions even if a rebase has moved its neighbours since).
    pub fn redo(&mut self) -> Result<Edit, EditError> {
        let step = self.redo.pop().ok_or(EditError::NothingToRedo)?;
        self.put(&step, StepEnd::After);
        let edit = self.edit_of(&step);
        self.undo.push(step);
        Ok(edit)
    }

    /// Replaces the model positions with a new projection of the same curves
    /// (after the mesh was exaggerated, or on coming back to this view), as
    /// §4.1 asks: "the sketch will be updated according to the latest
    /// exaggerated model". What a user expects:
    ///
    /// * points they never drew over follow the new model, erased or not (an
    ///   erased point's position only guides where a redraw matches and how
    ///   it is spaced);
    /// * points they drew stay exactly where they drew them: their strokes are
    ///   the intent, and the handle deformation pulls the model onto them;
    /// * pending gaps stay erased, and undo and redo keep working: undoing a
    ///   draw brings its points back to the new model positions.
    ///
    /// Drawn ends are not re-snapped to moved neighbours: that would change
    /// the drawing behind the user's back. Curves are matched by key and must
    /// keep their point counts and closedness; on error nothing changes.
    pub fn rebase(&mut self, curves: &FeatureCurves) -> Result<(), SketchError> {
        for &(key, _) in &curves.curves {
            if !self.curves.iter().any(|c| c.key == key) {
                return Err(SketchError::UnexpectedCurve { key });
            }
        }
        let mut models = Vec::with_capacity(self.curves.len());
        for c in &self.curves {
            let mut found = curves.curves.iter().filter(|(k, _)| *k == c.key);
            let (Some((_, new)), None) = (found.next(), found.next()) else {
                return Err(match curves.get(c.key) {
                    Some(_) => SketchError::DuplicateCurve { key: c.key },
                    None => SketchError::MissingCurve { key: c.key },
                });
            };
            if new.points.len() != c.model.len() {
                return Err(SketchError::PointCountChanged {
                    key: c.key,
                    expected: c.model.len(),
                    got: new.points.len(),
                });
            }
            if new.closed != c.closed {
                return Err(SketchError::ClosednessChanged { key: c.key });
            }
            check_finite(c.key, &new.points)?;
            models.push(new.points.clone());
        }
        for (c, model) in self.curves.iter_mut().zip(models) {
            c.model = model;
        }
        Ok(())
    }

    fn validate(&self, stroke: &Stroke) -> Result<(), StrokeError> {
        let samples = &stroke.samples;
        if samples.len() < 2 {
            return Err(StrokeError::TooFewSamples { got: samples.len() });
        }
        for (index, s) in samples.iter().enumerate() {
            let non_finite = |field| Err(StrokeError::NonFinite { index, field });
            if !(s.x.is_finite() && s.y.is_finite()) {
                return non_finite("position");
            }
            if !s.pressure.is_finite() {
                return non_finite("pressure");
            }
            if !s.t_ms.is_finite() {
                return non_finite("time");
            }
            if !(0.0..=1.0).contains(&s.pressure) {
                return Err(StrokeError::PressureOutOfRange {
                    index,
                    pressure: s.pressure,
                });
            }
            if !(0.0..=self.width).contains(&s.x) || !(0.0..=self.height).contains(&s.y) {
                return Err(StrokeError::OutsideView {
                    index,
                    x: s.x,
                    y: s.y,
                    width: self.width,
                    height: self.height,
                });
            }
            if index > 0 && s.t_ms < samples[index - 1].t_ms {
                return Err(StrokeError::TimeBackwards {
                    index,
                    t_ms: s.t_ms,
                    previous_ms: samples[index - 1].t_ms,
                });
            }
        }
        Ok(())
    }

    fn plan_erase(&self, path: &[[f32; 2]]) -> Result<Step, StrokeError> {
        let radius = self.options.eraser_radius;
        let mut changes = Vec::new();
        for (ci, c) in self.curves.iter().enumerate() {
            let indices: Vec<usize> = (0..c.model.len())
                .filter(|&i| !c.erased[i] && distance_to_polyline(c.position(i), path, false) <= radius)
                .collect();
            if indices.is_empty() {
                continue;
            }
            let before: Vec<PointState> = indices.iter().map(|&i| c.state(i)).collect();
            let after = before
                .iter()
                .map(|s| PointState {
                    erased: true,
                    drawn: s.drawn,
                })
                .collect();
            changes.push(Change {
                curve: ci,
                indices,
                before,
                after,
            });
        }
        if changes.is_empty() {
            return Err(StrokeError::ErasedNothing { radius });
        }
        Ok(Step {
            tool: Tool::Erase,
            changes,
        })
    }

    fn plan_draw(&self, path: &[[f32; 2]]) -> Result<Step, StrokeError> {
        let gaps: Vec<Gap> = self
            .curves
            .iter()
            .enumerate()
            .flat_map(|(ci, c)| gaps_of(ci, c))
            .collect();
        if gaps.is_empty() {
            return Err(StrokeError::NoGap);
        }
        if polyline_length(path) <= f32::EPSILON {
            return Err(StrokeError::NoLength);
        }
        let snap_distance = self.options.snap_distance;
        let mut nearest = f32::INFINITY;
        let mut best: Option<(&Gap, Fit)> = None;
        for gap in &gaps {
            let fit = self.fit(gap, path);
            nearest = nearest.min(fit.reach);
            if fit.reach > snap_distance {
                continue;
            }
            // Gaps between the same kept points (a closed mouth's inner lips
            // erased but for their corners) tie on their ends: the stroke
            // goes to the one it runs along, and of two that lie alike (the
            // closed mouth's) to the one it lies outside of (the lower lip
            // drawn lower opens the mouth; it does not cross the upper).
            let better = best.is_none_or(|(g, b)| {
                if (fit.cost - b.cost).abs() > ENDS_TIE_PX {
                    return fit.cost < b.cost;
                }
                let along = |g: &Gap| mean_curve_distance(path, &self.old_polyline(g), false);
                let (here, there) = (along(gap), along(g));
                if (here - there).abs() > ENDS_TIE_PX {
                    return here < there;
                }
                self.outside(gap, path) > self.outside(g, path)
            });
            if better {
                best = Some((gap, fit));
            }
        }
        let Some((gap, fit)) = best else {
            return Err(StrokeError::NoGapNear {
                distance: nearest,
                snap_distance,
            });
        };
        let c = &self.curves[gap.curve];
        let placed = match fit.reversed {
            Some(reversed) => self.fill(gap, path, reversed),
            None => self.placement(gap, path),
        };
        let before = gap.run.iter().map(|&i| c.state(i)).collect();
        let after = placed
            .into_iter()
            .map(|p| PointState {
                erased: false,
                drawn: Some(p),
            })
            .collect();
        Ok(Step {
            tool: Tool::Draw,
            changes: vec![Change {
                curve: gap.curve,
                indices: gap.run.clone(),
                before,
                after,
            }],
        })
    }

    /// How `path` fits `gap`, and which way round it would run.
    fn fit(&self, gap: &Gap, path: &[[f32; 2]]) -> Fit {
        let c = &self.curves[gap.curve];
        let (a, b) = (path[0], path[path.len() - 1]);
        match (gap.before.map(|i| c.position(i)), gap.after.map(|i| c.position(i))) {
            (Some(s), Some(_)) if gap.before == gap.after => {
                // Both ends meet the one kept point: they cannot say which
                // way round the stroke goes.
                let (da, db) = (distance(a, s), distance(b, s));
                Fit {
                    cost: da + db,
                    reach: da.max(db),
                    reversed: None,
                }
            }
            (Some(s), Some(e)) => {
                let forward = (distance(a, s), distance(b, e));
                let backward = (distance(b, s), distance(a, e));
                let reversed = backward.0 + backward.1 < forward.0 + forward.1;
                let (d0, d1) = if reversed { backward } else { forward };
                Fit {
                    cost: d0 + d1,
                    reach: d0.max(d1),
                    reversed: Some(reversed),
                }
            }
            // The stroke's end nearer the neighbour attaches to it; the other
            // becomes the curve's free end.
            (None, Some(e)) => {
                let (da, db) = (distance(a, e), distance(b, e));
                Fit {
                    cost: da.min(db),
                    reach: da.min(db),
                    reversed: Some(da < db),
                }
            }
            (Some(s), None) => {
                let (da, db) = (distance(a, s), distance(b, s));
                Fit {
                    cost: da.min(db),
                    reach: da.min(db),
                    reversed: Some(db < da),
                }
            }
            (None, None) => {
                let old = self.old_polyline(gap);
                let d = mean_curve_distance(path, &old, c.closed);
                let reversed = if c.closed {
                    None
                } else {
                    let (o0, o1) = (old[0], old[old.len() - 1]);
                    Some(distance(b, o0) + distance(a, o1) < distance(a, o0) + distance(b, o1))
                };
                Fit {
                    cost: d,
                    reach: d,
                    reversed,
                }
            }
        }
    }

    /// The gap's new points where the stroke's ends cannot say which way
    /// round `path` redraws a loop's `gap` (the whole loop, or all but one
    /// point): [`Sketch::fill`] run the way that keeps the gap's points in
    /// their places on its shape ([`shape_misfit`]). The loops' windings
    /// cannot say it: a nose seen from above projects as a figure eight,
    /// whose signed area is its two lobes' difference.
    fn placement(&self, gap: &Gap, path: &[[f32; 2]]) -> Vec<[f32; 2]> {
        let c = &self.curves[gap.curve];
        let old = normalized(&gap.run.iter().map(|&i| c.position(i)).collect::<Vec<_>>());
        let [ahead, behind] = [false, true].map(|reversed| self.fill(gap, path, reversed));
        if shape_misfit(&behind, &old) < shape_misfit(&ahead, &old) {
            behind
        } else {
            ahead
        }
    }

    /// How far `path` lies outside the closed curve along `gap` (px, mean
    /// over its samples, by the outward side of the gap's nearest segment);
    /// 0 on an open curve, which has no outside.
    fn outside(&self, gap: &Gap, path: &[[f32; 2]]) -> f32 {
        let c = &self.curves[gap.curve];
        if !c.closed {
            return 0.0;
        }
        let whole: Vec<[f32; 2]> = (0..c.model.len()).map(|i| c.position(i)).collect();
        // Positive area: the inside lies to the left of the curve's run.
        let out = -signed_area(&whole).signum();
        let old = self.old_polyline(gap);
        let side = |p: [f32; 2]| {
            let nearest = old
                .windows(2)
                .map(|w| (distance_to_polyline(p, w, false), w))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            nearest.map_or(0.0, |(d, w)| {
                let (e, q) = ([w[1][0] - w[0][0], w[1][1] - w[0][1]], [p[0] - w[0][0], p[1] - w[0][1]]);
                d * out * (e[0] * q[1] - e[1] * q[0]).signum()
            })
        };
        path.iter().map(|&p| side(p)).sum::<f32>() / path.len() as f32
    }

    /// The gap's points at their current positions, with its neighbours at
    /// the ends where it has them.
    fn old_polyline(&self, gap: &Gap) -> Vec<[f32; 2]> {
        let c = &self.curves[gap.curve];
        gap.before
            .iter()
            .chain(&gap.run)
            .chain(&gap.after)
            .map(|&i| c.position(i))
            .collect()
    }

    /// New positions for the gap's points, in its order: the stroke oriented
    /// from the gap's start to its end, snapped onto the neighbours, and
    /// sampled at the old points' relative arc-length positions (uniform
    /// where the old points had no length).
    fn fill(&self, gap: &Gap, path: &[[f32; 2]], reversed: bool) -> Vec<[f32; 2]> {
        let c = &self.curves[gap.curve];
        let mut stroke = path.to_vec();
        if reversed {
            stroke.reverse();
        }
        let old = self.old_polyline(gap);
        if gap.before.is_none() && gap.after.is_none() && c.closed {
            return fill_loop(&stroke, &old);
        }
        let fractions = arc_fractions(&old);
        let start = gap.before.map(|i| c.position(i));
        let end = gap.after.map(|i| c.position(i));
        snap(&mut stroke, start, end);
        let offset = usize::from(start.is_some());
        let cum = cumulative_lengths(&stroke);
        let total = cum[cum.len() - 1];
        fractions[offset..offset + gap.run.len()]
            .iter()
            .map(|&f| point_at(&stroke, &cum, f * total))
            .collect()
    }

    /// Puts the points `step` changed as they were at its `end`.
    fn put(&mut self, step: &Step, end: StepEnd) {
        for change in &step.changes {
            let c = &mut self.curves[change.curve];
            let states = match end {
                StepEnd::Before => &change.before,
                StepEnd::After => &change.after,
            };
            for (&i, s) in change.indices.iter().zip(states) {
                c.erased[i] = s.erased;
                c.drawn[i] = s.drawn;
            }
        }
    }

    fn edit_of(&self, step: &Step) -> Edit {
        let changes = step
            .changes
            .iter()
            .map(|ch| CurveChange {
                curve: self.curves[ch.curve].key,
                indices: ch.indices.clone(),
            })
            .collect();
        Edit {
            tool: step.tool,
            changes,
        }
    }
}

fn check_finite(key: &'static str, points: &[[f32; 2]]) -> Result<(), SketchError> {
    match points.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        Some(index) => Err(SketchError::NonFinitePoint { key, index }),
        None => Ok(()),
    }
}

/// The gaps of one curve, in index order.
fn gaps_of(ci: usize, c: &CurveState) -> Vec<Gap> {
    let n = c.erased.len();
    let Some(first_kept) = c.erased.iter().position(|&e| !e) else {
        return vec![Gap {
            curve: ci,
            run: (0..n).collect(),
            before: None,
            after: None,
        }];
    };
    let mut gaps = Vec::new();
    let mut run = Vec::new();
    if c.closed {
        // Walk once round from a kept point back to it, so runs that wrap
        // past the last index come out whole.
        let mut previous = first_kept;
        for j in 1..=n {
            let i = (first_kept + j) % n;
            if c.erased[i] {
                run.push(i);
            } else {
                if !run.is_empty() {
                    gaps.push(Gap {
                        curve: ci,
                        run: std::mem::take(&mut run),
                        before: Some(previous),
                        after: Some(i),
                    });
                }
                previous = i;
            }
        }
    } else {
        for i in 0..n {
            if c.erased[i] {
                run.push(i);
            } else if !run.is_empty() {
                let before = run[0].checked_sub(1);
                gaps.push(Gap {
                    curve: ci,
                    run: std::mem::take(&mut run),
                    before,
                    after: Some(i),
                });
            }
        }
        if !run.is_empty() {
            let before = run[0].checked_sub(1);
            gaps.push(Gap {
                curve: ci,
                run,
                before,
                after: None,
            });
        }
    }
    gaps
}

/// Moves `stroke`'s ends exactly onto `start` and `end` (an absent one stays
/// put), spreading each end's offset linearly over the arc length so the
/// shape between is kept: the paper's auto-snapping.
fn snap(stroke: &mut [[f32; 2]], start: Option<[f32; 2]>, end: Option<[f32; 2]>) {
    let last = stroke.len() - 1;
    let offset = |target: Option<[f32; 2]>, p: [f32; 2]| target.map_or([0.0, 0.0], |t| [t[0] - p[0], t[1] - p[1]]);
    let (d0, d1) = (offset(start, stroke[0]), offset(end, stroke[last]));
    let cum = cumulative_lengths(stroke);
    let total = cum[last];
    for (i, p) in stroke.iter_mut().enumerate() {
        let u = if total > 0.0 {
            cum[i] / total
        } else {
            i as f32 / last as f32
        };
        p[0] += (1.0 - u) * d0[0] + u * d1[0];
        p[1] += (1.0 - u) * d0[1] + u * d1[1];
    }
    // Exactly, not up to rounding: the curve must close.
    if let Some(s) = start {
        stroke[0] = s;
    }
    if let Some(e) = end {
        stroke[last] = e;
    }
}

/// A fully erased closed curve redrawn: the stroke, closed by joining its
/// ends, sampled at the old loop's arc-length fractions from the start round
/// it that keeps the points in their places on the loop's shape
/// ([`shape_misfit`], to a quarter of the new loop's length over the old
/// point count, each start scored on the loop sampled at those quarters). `stroke` is
/// already oriented like `old`. (The old first point's projection onto the
/// new loop is no start: on a thin loop redrawn larger, a nose seen from
/// above, it can lie on the far arc and turn the loop half round, its left
/// points placed on the right.)
fn fill_loop(stroke: &[[f32; 2]], old: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut old_loop = old.to_vec();
    old_loop.push(old[0]);
    let fractions = &arc_fractions(&old_loop)[..old.len()];
    let mut ring = stroke.to_vec();
    ring.push(stroke[0]);
    let cum = cumulative_lengths(&ring);
    let total = cum[cum.len() - 1];
    let starts = 4 * old.len();
    let at = |s: f32| point_at(&ring, &cum, if s >= total { s - total } else { s });
    // Twice round, so that a start's points are read without wrapping.
    let samples: Vec<[f32; 2]> = (0..2 * starts)
        .map(|k| at((k % starts) as f32 * total / starts as f32))
        .collect();
    let steps: Vec<usize> = fractions
        .iter()
        .map(|&f| (f * starts as f32).round() as usize)
        .collect();
    let old_shape = normalized(old);
    let mut placed = vec![[0.0; 2]; old.len()];
    let mut best_of = |ks: &mut dyn Iterator<Item = usize>| {
        let mut best = (0, f32::INFINITY);
        for k in ks {
            for (p, &j) in placed.iter_mut().zip(&steps) {
                *p = samples[k % starts + j];
            }
            let misfit = shape_misfit(&placed, &old_shape);
            if misfit < best.1 {
                best = (k % starts, misfit);
            }
        }
        best.0
    };
    // One start per old point's spacing, then the quarter steps beside the best.
    let coarse = best_of(&mut (0..starts).step_by(4));
    let best = best_of(&mut (starts + coarse - 3..=starts + coarse + 3));
    let s0 = best as f32 * total / starts as f32;
    fractions.iter().map(|&f| at(s0 + f * total)).collect()
}

/// `pts` moved to their mean and scaled to unit RMS radius: a point set's
/// shape, whatever its place and size.
fn normalized(pts: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let n = pts.len().max(1) as f32;
    let c = pts.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let r2 = pts
        .iter()
        .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
        .sum::<f32>()
        / n;
    let k = if r2 > 0.0 { r2.sqrt().recip() } else { 1.0 };
    pts.iter().map(|p| [(p[0] - c[0]) * k, (p[1] - c[1]) * k]).collect()
}

/// How far the points `placed` stand from their places on the shape
/// `old_shape` ([`normalized`] old points): Σ |p̂_i − ô_i|² with `placed`
/// normalized too, so that a loop redrawn larger or further down keeps its
/// correspondence (raw distances pull a grown loop's points towards the
/// old, smaller one).
fn shape_misfit(placed: &[[f32; 2]], old_shape: &[[f32; 2]]) -> f32 {
    normalized(placed)
        .iter()
        .zip(old_shape)
        .map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::face_topology::FaceTopology;
    use crate::sketch::curves::front_curves;
    use caric_geometry::polyline2::{lerp, segment_parameter, signed_area};
    use caric_testkit::noise::Lcg;

    const W: f32 = 400.0;
    const H: f32 = 400.0;
    const OPTIONS: SketchOptions = SketchOptions {
        eraser_radius: 5.0,
        snap_distance: 20.0,
    };

    /// `n` points on a circle, counter-clockwise in angle, point 0 at angle 0.
    fn circle(center: [f32; 2], radius: f32, n: usize) -> Polyline {
        let points = (0..n)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
            })
            .collect();
        Polyline { closed: true, points }
    }

    /// A closed 40-point silhouette (9° apart) and an open 20-point brow
    /// along y = 40, x = 100, 110, ..., 290.
    fn curves() -> FeatureCurves {
        let brow = Polyline {
            closed: false,
            points: (0..20).map(|i| [100.0 + 10.0 * i as f32, 40.0]).collect(),
        };
        FeatureCurves {
            curves: vec![("silhouette", circle([200.0, 200.0], 100.0, 40)), ("brow", brow)],
        }
    }

    fn sketch() -> Sketch {
        Sketch::new(&curves(), W, H, OPTIONS).unwrap()
    }

    fn stroke(tool: Tool, points: &[[f32; 2]]) -> Stroke {
        let samples = points
            .iter()
            .enumerate()
            .map(|(i, p)| PenSample {
                x: p[0],
                y: p[1],
                pressure: 0.5,
                t_ms: 8.0 * i as f64,
            })
            .collect();
        Stroke { tool, samples }
    }

    /// `n + 1` samples from `a` to `b`.
    fn line(a: [f32; 2], b: [f32; 2], n: usize) -> Vec<[f32; 2]> {
        (0..=n).map(|i| lerp(a, b, i as f32 / n as f32)).collect()
    }

    /// `n + 1` samples along the silhouette circle between two angles (degrees).
    fn arc(from_deg: f32, to_deg: f32, n: usize) -> Vec<[f32; 2]> {
        (0..=n)
            .map(|i| {
                let a = (from_deg + (to_deg - from_deg) * i as f32 / n as f32).to_radians();
                [200.0 + 100.0 * a.cos(), 200.0 + 100.0 * a.sin()]
            })
            .collect()
    }

    fn add(p: [f32; 2], d: [f32; 2]) -> [f32; 2] {
        [p[0] + d[0], p[1] + d[1]]
    }

    fn curve<'a>(curves: &'a [SketchCurve], key: &str) -> &'a SketchCurve {
        curves.iter().find(|c| c.key == key).unwrap()
    }

    fn erased_indices(s: &Sketch, key: &str) -> Vec<usize> {
        let curves = s.curves();
        let c = curve(&curves, key);
        (0..c.points.len()).filter(|&i| c.erased[i]).collect()
    }

    #[test]
    fn erase_then_redraw_a_middle_run_snaps_and_keeps_the_point_count() {
        let mut s = sketch();
        let old = s.curves();
        let edit = s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        // ±18°, ±9° and 0°: the run wraps past the last index.
        assert_eq!(
            edit,
            Edit {
                tool: Tool::Erase,
                changes: vec![CurveChange {
                    curve: "silhouette",
                    indices: vec![0, 1, 2, 38, 39]
                }]
            }
        );
        assert!(s.has_pending_gaps());

        // Drawn from the gap's end neighbour (3) to its start (37), 4 px off.
        let sil = curve(&old, "silhouette");
        let (start, end) = (sil.points[37], sil.points[3]);
        let offset = [4.0, -3.0];
        let edit = s
            .apply(&stroke(Tool::Draw, &line(add(end, offset), add(start, offset), 30)))
            .unwrap();
        assert_eq!(
            edit,
            Edit {
                tool: Tool::Draw,
                changes: vec![CurveChange {
                    curve: "silhouette",
                    indices: vec![38, 39, 0, 1, 2]
                }]
            }
        );

        let now = s.curves();
        let sil = curve(&now, "silhouette");
        assert_eq!(sil.points.len(), 40);
        assert!(!s.has_pending_gaps());
        // The neighbours did not move; a straight stroke snapped at both ends
        // is the chord between them, and the old points were evenly spaced.
        assert_eq!((sil.points[37], sil.points[3]), (start, end));
        for (k, &i) in [38, 39, 0, 1, 2].iter().enumerate() {
            let want = lerp(start, end, (k + 1) as f32 / 6.0);
            assert!(
                distance(sil.points[i], want) < 1e-3,
                "point {i}: {:?} vs {want:?}",
                sil.points[i]
            );
            assert!(sil.drawn[i] && !sil.erased[i]);
        }
        // Untouched points are untouched.
        assert_eq!(sil.points[4..38], curve(&old, "silhouette").points[4..38]);
        assert!(!sil.drawn[37] && !sil.drawn[3]);
    }

    #[test]
    fn of_two_gaps_between_the_same_points_a_stroke_fills_the_one_it_runs_along() {
        // A closed mouth's inner lips: the upper and lower halves nearly
        // coincide, so one eraser pass takes both but the corners. 2 px
        // apart the stroke runs nearer the upper; 0.2 px apart it runs
        // alike along both and lies outside the upper.
        for apart in [2.0, 0.2] {
            redraw_the_upper_of_two_gaps(apart);
        }
    }

    fn redraw_the_upper_of_two_gaps(apart: f32) {
        let lip = Polyline {
            closed: true,
            points: (0..12)
                .map(|i| {
                    let a = std::f32::consts::TAU * i as f32 / 12.0;
                    [200.0 + 40.0 * a.cos(), 300.0 + apart * a.sin()]
                })
                .collect(),
        };
        let curves = FeatureCurves {
            curves: vec![("lips_inner", lip.clone())],
        };
        let mut s = Sketch::new(&curves, W, H, OPTIONS).unwrap();
        s.apply(&stroke(Tool::Erase, &line([170.0, 300.0], [230.0, 300.0], 30)))
            .unwrap();
        assert_eq!(erased_indices(&s, "lips_inner"), vec![1, 2, 3, 4, 5, 7, 8, 9, 10, 11]);
        // The upper half (y down: points 7..=11, the second gap along the
        // curve) redrawn 12 px higher, corner to corner.
        let (left, right) = (lip.points[6], lip.points[0]);
        let mut high = line(left, [200.0, 286.0], 10);
        high.extend(line([200.0, 286.0], right, 10));
        s.apply(&stroke(Tool::Draw, &high)).unwrap();
        let now = s.curves();
        let c = curve(&now, "lips_inner");
        for i in 7..=11 {
            assert!(
                c.drawn[i] && c.points[i][1] < lip.points[i][1],
                "upper point {i}: {:?}",
                c.points[i]
            );
        }
        assert!(c.points[9][1] < 288.0, "the middle at {:?}", c.points[9]);
        for i in 1..=5 {
            assert!(c.erased[i], "lower point {i} should still be erased");
        }
    }

    #[test]
    fn snapping_spreads_the_end_offsets_along_a_curved_stroke() {
        let mut s = sketch();
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        let old = s.curves();
        let (start, end) = (
            curve(&old, "silhouette").points[37],
            curve(&old, "silhouette").points[3],
        );
        // The chord between the neighbours, bulged 20 px outward, drawn 6 px
        // to the right of both of them.
        let samples: Vec<[f32; 2]> = (0..=50)
            .map(|i| {
                let t = i as f32 / 50.0;
                add(
                    lerp(start, end, t),
                    [6.0 + 20.0 * (std::f32::consts::PI * t).sin(), 0.0],
                )
            })
            .collect();
        s.apply(&stroke(Tool::Draw, &samples)).unwrap();
        let now = s.curves();
        let sil = curve(&now, "silhouette");
        let order = [37, 38, 39, 0, 1, 2, 3];
        let ys: Vec<f32> = order.iter().map(|&i| sil.points[i][1]).collect();
        assert!(
            ys.windows(2).all(|w| w[0] < w[1]),
            "points out of order along the stroke: {ys:?}"
        );
        // Equal offsets at both ends shift the whole stroke: the bulge
        // survives, and the middle point sits on its crest.
        assert!(
            (sil.points[0][0] - (start[0] + 20.0)).abs() < 1e-2,
            "{:?}",
            sil.points[0]
        );
        assert!((sil.points[0][1] - 200.0).abs() < 1e-2, "{:?}", sil.points[0]);
    }

    #[test]
    fn an_open_curve_end_attaches_one_end_and_keeps_the_other_free() {
        let mut s = sketch();
        // Points 16..=19 (x = 260..290); point 15 at x = 250 is 6 px away.
        let edit = s
            .apply(&stroke(Tool::Erase, &line([256.0, 40.0], [300.0, 40.0], 10)))
            .unwrap();
        assert_eq!(
            edit.changes,
            vec![CurveChange {
                curve: "brow",
                indices: vec![16, 17, 18, 19]
            }]
        );
        // Drawn free end first: the end near point 15 attaches.
        s.apply(&stroke(Tool::Draw, &line([330.0, 80.0], [252.0, 42.0], 20)))
            .unwrap();
        let now = s.curves();
        let brow = curve(&now, "brow");
        assert_eq!(brow.points.len(), 20);
        assert_eq!(brow.points[19], [330.0, 80.0], "the free end is the stroke's, exactly");
        for (k, i) in (16..20).enumerate() {
            let want = lerp([250.0, 40.0], [330.0, 80.0], (k + 1) as f32 / 4.0);
            assert!(
                distance(brow.points[i], want) < 1e-3,
                "point {i}: {:?} vs {want:?}",
                brow.points[i]
            );
        }

        // The start of the curve: the stroke's end nearer point 3 attaches.
        s.apply(&stroke(Tool::Erase, &line([90.0, 40.0], [124.0, 40.0], 10)))
            .unwrap();
        assert_eq!(erased_indices(&s, "brow"), vec![0, 1, 2]);
        s.apply(&stroke(Tool::Draw, &line([133.0, 41.0], [80.0, 20.0], 10)))
            .unwrap();
        let now = s.curves();
        let brow = curve(&now, "brow");
        assert_eq!(brow.points[0], [80.0, 20.0]);
        assert!(brow.points[0][0] < brow.points[1][0] && brow.points[1][0] < brow.points[2][0]);
        assert!(distance(brow.points[2], lerp([80.0, 20.0], [130.0, 40.0], 2.0 / 3.0)) < 1e-3);
    }

    #[test]
    fn a_fully_erased_open_curve_takes_a_stroke_near_it_in_its_own_direction() {
        let mut s = sketch();
        s.apply(&stroke(Tool::Erase, &line([95.0, 40.0], [295.0, 40.0], 50)))
            .unwrap();
        assert_eq!(erased_indices(&s, "brow").len(), 20);
        // Drawn right to left, 8 px higher: point 0 goes to the left end.
        s.apply(&stroke(Tool::Draw, &line([290.0, 32.0], [100.0, 32.0], 40)))
            .unwrap();
        let now = s.curves();
        let brow = curve(&now, "brow");
        for (i, p) in brow.points.iter().enumerate() {
            assert!(distance(*p, [100.0 + 10.0 * i as f32, 32.0]) < 1e-3, "point {i}: {p:?}");
        }
    }

    #[test]
    fn an_eraser_that_touches_nothing_is_refused() {
        let mut s = sketch();
        let before = s.curves();
        assert_eq!(
            s.apply(&stroke(Tool::Erase, &line([10.0, 390.0], [50.0, 390.0], 5))),
            Err(StrokeError::ErasedNothing { radius: 5.0 })
        );
        assert_eq!(s.curves(), before);
        assert!(!s.can_undo());
        // Over points that are already erased, it erases nothing either.
        s.apply(&stroke(Tool::Erase, &arc(-5.0, 5.0, 4))).unwrap();
        let before = s.curves();
        assert!(matches!(
            s.apply(&stroke(Tool::Erase, &arc(-3.0, 3.0, 4))),
            Err(StrokeError::ErasedNothing { .. })
        ));
        assert_eq!(s.curves(), before);
    }

    #[test]
    fn the_eraser_measures_to_its_segments_not_just_its_samples() {
        let mut s = sketch();
        // Two samples 60 px either side of brow point 10 (x = 200): only the
        // segment between them passes within the radius of any point.
        let edit = s.apply(&stroke(Tool::Erase, &[[140.0, 43.0], [260.0, 43.0]])).unwrap();
        assert_eq!(edit.changes[0].indices, (4..=16).collect::<Vec<_>>());
    }

    #[test]
    fn drawing_with_nothing_erased_is_refused() {
        let mut s = sketch();
        let before = s.curves();
        assert_eq!(
            s.apply(&stroke(Tool::Draw, &line([100.0, 100.0], [200.0, 100.0], 5))),
            Err(StrokeError::NoGap)
        );
        assert_eq!(s.curves(), before);
    }

    #[test]
    fn drawing_far_from_the_gap_is_refused_with_the_distance() {
        let mut s = sketch();
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        let before = s.curves();
        let sil = curve(&before, "silhouette");
        let (start, end) = (sil.points[37], sil.points[3]);
        let err = s
            .apply(&stroke(
                Tool::Draw,
                &line(add(start, [50.0, 0.0]), add(end, [50.0, 0.0]), 10),
            ))
            .unwrap_err();
        let StrokeError::NoGapNear {
            distance,
            snap_distance,
        } = err
        else {
            panic!("{err:?}")
        };
        assert!((distance - 50.0).abs() < 1e-3, "{distance}");
        assert_eq!(snap_distance, 20.0);
        assert_eq!(s.curves(), before);
        assert!(err.to_string().contains("50"), "{err}");
        // A stroke of no length is refused too.
        assert_eq!(
            s.apply(&stroke(Tool::Draw, &[start, start])),
            Err(StrokeError::NoLength)
        );
        assert_eq!(s.curves(), before);
    }

    #[test]
    fn malformed_strokes_are_refused_and_change_nothing() {
        let mut s = sketch();
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        let before = s.curves();
        let good = stroke(Tool::Erase, &arc(80.0, 100.0, 10));
        let with = |f: &dyn Fn(&mut Vec<PenSample>)| {
            let mut st = good.clone();
            f(&mut st.samples);
            st
        };
        type Expect = fn(&StrokeError) -> bool;
        let cases: Vec<(Stroke, Expect)> = vec![
            (with(&|v| v.truncate(1)), |e| {
                matches!(e, StrokeError::TooFewSamples { got: 1 })
            }),
            (with(&|v| v.clear()), |e| {
                matches!(e, StrokeError::TooFewSamples { got: 0 })
            }),
            (with(&|v| v[3].x = f32::NAN), |e| {
                matches!(
                    e,
                    StrokeError::NonFinite {
                        index: 3,
                        field: "position"
                    }
                )
            }),
            (with(&|v| v[2].pressure = f32::NAN), |e| {
                matches!(
                    e,
                    StrokeError::NonFinite {
                        index: 2,
                        field: "pressure"
                    }
                )
            }),
            (with(&|v| v[4].t_ms = f64::INFINITY), |e| {
                matches!(
                    e,
                    StrokeError::NonFinite {
                        index: 4,
                        field: "time"
                    }
                )
            }),
            (with(&|v| v[1].pressure = 1.5), |e| {
                matches!(e, StrokeError::PressureOutOfRange { index: 1, .. })
            }),
            (with(&|v| v[5].x = -0.5), |e| {
                matches!(e, StrokeError::OutsideView { index: 5, .. })
            }),
            (with(&|v| v[6].y = H + 1.0), |e| {
                matches!(e, StrokeError::OutsideView { index: 6, .. })
            }),
            (with(&|v| v[7].t_ms = v[6].t_ms - 1.0), |e| {
                matches!(e, StrokeError::TimeBackwards { index: 7, .. })
            }),
        ];
        for (st, expected) in cases {
            for tool in [Tool::Erase, Tool::Draw] {
                let st = Stroke { tool, ..st.clone() };
                let err = s.apply(&st).unwrap_err();
                assert!(expected(&err), "{err:?}");
                assert_eq!(s.curves(), before);
            }
        }
        // Equal times and the view's very edges are fine.
        let edge = with(&|v| {
            v[1].t_ms = v[0].t_ms;
            v[0].x = W;
        });
        assert!(s.apply(&edge).is_ok());
    }

    #[test]
    fn undo_and_redo_restore_exact_states() {
        let mut s = sketch();
        let s0 = s.curves();
        let erase = s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        let s1 = s.curves();
        let sil = curve(&s0, "silhouette");
        let draw = s
            .apply(&stroke(
                Tool::Draw,
                &line(add(sil.points[3], [5.0, 1.0]), add(sil.points[37], [5.0, -1.0]), 9),
            ))
            .unwrap();
        let s2 = s.curves();
        assert_ne!(s1, s2);

        assert_eq!(s.undo(), Ok(draw.clone()));
        assert_eq!(s.curves(), s1);
        assert_eq!(s.undo(), Ok(erase.clone()));
        assert_eq!(s.curves(), s0);
        assert_eq!(s.undo(), Err(EditError::NothingToUndo));
        assert_eq!(s.curves(), s0);
        assert_eq!(s.redo(), Ok(erase));
        assert_eq!(s.curves(), s1);
        assert_eq!(s.redo(), Ok(draw));
        assert_eq!(s.curves(), s2);
        assert_eq!(s.redo(), Err(EditError::NothingToRedo));
        assert_eq!(s.curves(), s2);
    }

    #[test]
    fn a_new_stroke_clears_redo() {
        let mut s = sketch();
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        s.undo().unwrap();
        assert!(s.can_redo());
        s.apply(&stroke(Tool::Erase, &arc(80.0, 100.0, 10))).unwrap();
        assert!(!s.can_redo());
        assert_eq!(s.redo(), Err(EditError::NothingToRedo));
        // A refused stroke does not clear it.
        s.undo().unwrap();
        assert!(s.apply(&stroke(Tool::Draw, &[[1.0, 1.0], [2.0, 2.0]])).is_err());
        assert!(s.can_redo());
    }

    #[test]
    fn two_gaps_on_one_curve_each_take_their_own_draw() {
        let mut s = sketch();
        let old = s.curves();
        let sil = curve(&old, "silhouette").clone();
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        s.apply(&stroke(Tool::Erase, &arc(160.0, 200.0, 40))).unwrap();
        assert_eq!(
            erased_indices(&s, "silhouette"),
            vec![0, 1, 2, 18, 19, 20, 21, 22, 38, 39]
        );

        // The left gap first (neighbours 17 and 23), drawn bottom to top.
        let edit = s
            .apply(&stroke(
                Tool::Draw,
                &line(add(sil.points[23], [-8.0, 0.0]), add(sil.points[17], [-8.0, 0.0]), 12),
            ))
            .unwrap();
        assert_eq!(
            edit.changes,
            vec![CurveChange {
                curve: "silhouette",
                indices: vec![18, 19, 20, 21, 22]
            }]
        );
        assert_eq!(erased_indices(&s, "silhouette"), vec![0, 1, 2, 38, 39]);
        let edit = s
            .apply(&stroke(
                Tool::Draw,
                &line(add(sil.points[37], [9.0, 0.0]), add(sil.points[3], [9.0, 0.0]), 12),
            ))
            .unwrap();
        assert_eq!(
            edit.changes,
            vec![CurveChange {
                curve: "silhouette",
                indices: vec![38, 39, 0, 1, 2]
            }]
        );
        assert!(!s.has_pending_gaps());
        let now = s.curves();
        let left = curve(&now, "silhouette").points[20];
        assert!((left[0] - sil.points[17][0]).abs() < 1e-3, "{left:?}");
    }

    #[test]
    fn a_fully_erased_closed_curve_is_redrawn_as_a_loop() {
        let eye = circle([300.0, 300.0], 20.0, 16);
        let fc = FeatureCurves {
            curves: vec![("eye", eye.clone())],
        };
        let mut s = Sketch::new(&fc, W, H, OPTIONS).unwrap();
        let trace: Vec<[f32; 2]> = (0..=64)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / 64.0;
                [300.0 + 20.0 * a.cos(), 300.0 + 20.0 * a.sin()]
            })
            .collect();
        s.apply(&stroke(Tool::Erase, &trace)).unwrap();
        assert_eq!(erased_indices(&s, "eye").len(), 16);
        assert!(s.handles().is_empty());

        // A bigger eye, started at 90° and drawn the other way round, its
        // ends a little apart: the loop is closed by joining them.
        let drawn: Vec<[f32; 2]> = (0..=60)
            .map(|i| {
                let a = (90.0 - 354.0 * i as f32 / 60.0f32).to_radians();
                [300.0 + 24.0 * a.cos(), 300.0 + 24.0 * a.sin()]
            })
            .collect();
        s.apply(&stroke(Tool::Draw, &drawn)).unwrap();
        let now = s.curves();
        let new = &curve(&now, "eye").points;
        assert_eq!(new.len(), 16);
        assert!(!s.has_pending_gaps());
        assert!(signed_area(new) * signed_area(&eye.points) > 0.0, "the winding is kept");
        for (i, p) in new.iter().enumerate() {
            let r = distance(*p, [300.0, 300.0]);
            assert!((r - 24.0).abs() < 0.1, "point {i} at radius {r}");
            // Point i stays near its old angle, 22.5° apart.
            let angle = (p[1] - 300.0).atan2(p[0] - 300.0).to_degrees().rem_euclid(360.0);
            let want = 22.5 * i as f32;
            let off = (angle - want + 180.0).rem_euclid(360.0) - 180.0;
            assert!(off.abs() < 1.0, "point {i} at {angle}°, expected {want}°");
        }
    }

    /// A nose seen from above: a thin crescent, erased whole and redrawn
    /// 1.8× wider and 1.6× longer about a point above it, so that its first
    /// point (the lower arc's middle) lies nearer the new upper arc than the
    /// new lower one. Each point goes where the enlargement takes it, not
    /// half round the loop (its left points on the right: the mesh folds).
    #[test]
    fn a_thin_loop_redrawn_larger_keeps_each_point_where_it_was_drawn() {
        // Round the loop, t in [0, 1): the lower arc from its middle to the
        // left end, the upper arc to the right end, the lower back.
        let at = |t: f32| {
            let (u, sag) = match t {
                t if t < 0.25 => (-4.0 * t, 4.0),
                t if t < 0.75 => (-1.0 + 4.0 * (t - 0.25), 1.0),
                t => (1.0 - 4.0 * (t - 0.75), 4.0),
            };
            [200.0 + 20.0 * u, 100.0 + sag * (1.0 - u * u)]
        };
        let nose = Polyline {
            closed: true,
            points: (0..32).map(|i| at(i as f32 / 32.0)).collect(),
        };
        let fc = FeatureCurves {
            curves: vec![("nose", nose.clone())],
        };
        let mut s = Sketch::new(&fc, W, H, OPTIONS).unwrap();
        let mut trace = nose.points.clone();
        trace.push(nose.points[0]);
        s.apply(&stroke(Tool::Erase, &trace)).unwrap();
        assert_eq!(erased_indices(&s, "nose").len(), 32);
        let grown = |p: [f32; 2]| [200.0 + 1.8 * (p[0] - 200.0), 90.0 + 1.6 * (p[1] - 90.0)];
        // Drawn the same way round from the grown first point, its ends a
        // little apart.
        let drawn: Vec<[f32; 2]> = (0..=120).map(|i| grown(at(0.98 * i as f32 / 120.0))).collect();
        s.apply(&stroke(Tool::Draw, &drawn)).unwrap();
        let now = s.curves();
        let new = &curve(&now, "nose").points;
        for (i, (p, q)) in new.iter().zip(&nose.points).enumerate() {
            let want = grown(*q);
            assert!(distance(*p, want) < 3.0, "point {i} at {p:?}, drawn at {want:?}");
        }
    }

    #[test]
    fn a_closed_curve_keeping_one_point_is_redrawn_round_it() {
        let eye = circle([300.0, 300.0], 20.0, 16);
        let fc = FeatureCurves {
            curves: vec![("eye", eye.clone())],
        };
        let mut s = Sketch::new(&fc, W, H, OPTIONS).unwrap();
        // All but point 0 (at angle 0).
        let trace: Vec<[f32; 2]> = (0..=60)
            .map(|i| {
                let a = (18.0 + 324.0 * i as f32 / 60.0f32).to_radians();
                [300.0 + 20.0 * a.cos(), 300.0 + 20.0 * a.sin()]
            })
            .collect();
        s.apply(&stroke(Tool::Erase, &trace)).unwrap();
        assert_eq!(erased_indices(&s, "eye"), (1..16).collect::<Vec<_>>());
        // Clockwise from just below point 0 round to just above it.
        let drawn: Vec<[f32; 2]> = (0..=60)
            .map(|i| {
                let a = (-3.0 - 354.0 * i as f32 / 60.0f32).to_radians();
                [300.0 + 20.0 * a.cos(), 300.0 + 20.0 * a.sin()]
            })
            .collect();
        let edit = s.apply(&stroke(Tool::Draw, &drawn)).unwrap();
        assert_eq!(edit.changes[0].indices, (1..16).collect::<Vec<_>>());
        let now = s.curves();
        let new = &curve(&now, "eye").points;
        assert_eq!(new[0], eye.points[0]);
        assert!(signed_area(new) * signed_area(&eye.points) > 0.0);
        for (i, p) in new.iter().enumerate() {
            assert!(
                distance(*p, eye.points[i]) < 1.5,
                "point {i}: {p:?} vs {:?}",
                eye.points[i]
            );
        }
    }

    #[test]
    fn handles_skip_pending_gaps() {
        let mut s = sketch();
        assert_eq!(s.handles().len(), 60);
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        let handles = s.handles();
        assert_eq!(handles.len(), 55);
        assert!(
            !handles
                .iter()
                .any(|h| h.curve == "silhouette" && [38, 39, 0, 1, 2].contains(&h.index))
        );
        let now = s.curves();
        for h in &handles {
            assert_eq!(h.target, curve(&now, h.curve).points[h.index]);
        }
        let sil = curve(&now, "silhouette");
        s.apply(&stroke(Tool::Draw, &line(sil.points[3], sil.points[37], 9)))
            .unwrap();
        let now = s.curves();
        let handles = s.handles();
        assert_eq!(handles.len(), 60);
        assert!(handles.iter().all(|h| h.target == curve(&now, h.curve).points[h.index]));
    }

    #[test]
    fn segments_show_the_gaps() {
        let mut s = sketch();
        let now = s.curves();
        assert_eq!(
            curve(&now, "silhouette").segments(),
            vec![Polyline {
                closed: true,
                points: curve(&now, "silhouette").points.clone()
            }]
        );
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        s.apply(&stroke(Tool::Erase, &line([150.0, 40.0], [170.0, 40.0], 4)))
            .unwrap();
        let now = s.curves();
        let sil = curve(&now, "silhouette");
        let segs = sil.segments();
        assert_eq!(segs.len(), 1);
        assert_eq!(segs[0].points, sil.points[3..38].to_vec());
        assert!(!segs[0].closed);
        let brow = curve(&now, "brow");
        let segs = brow.segments();
        assert_eq!(segs.iter().map(|p| p.points.len()).collect::<Vec<_>>(), vec![5, 12]);
    }

    #[test]
    fn rebase_moves_the_model_and_keeps_what_was_drawn() {
        let mut s = sketch();
        s.apply(&stroke(Tool::Erase, &arc(-20.0, 20.0, 40))).unwrap();
        let now = s.curves();
        let sil = curve(&now, "silhouette");
        s.apply(&stroke(
            Tool::Draw,
            &line(add(sil.points[3], [3.0, 0.0]), add(sil.points[37], [3.0, 0.0]), 9),
        ))
        .unwrap();
        s.apply(&stroke(Tool::Erase, &arc(80.0, 100.0, 10))).unwrap();
        let before = s.curves();

        let mut moved = curves();
        for (_, c) in &mut moved.curves {
            for p in &mut c.points {
                p[0] += 5.0;
            }
        }
        s.rebase(&moved).unwrap();
        let after = s.curves();
        for (b, a) in before.iter().zip(&after) {
            assert_eq!((&b.erased, &b.drawn), (&a.erased, &a.drawn));
            for i in 0..b.points.len() {
                let shift = if b.drawn[i] { 0.0 } else { 5.0 };
                assert_eq!(a.points[i], [b.points[i][0] + shift, b.points[i][1]], "{} {i}", a.key);
            }
        }
        // Undoing the draw brings its points back onto the new model.
        s.undo().unwrap();
        s.undo().unwrap();
        let undone = s.curves();
        assert_eq!(
            curve(&undone, "silhouette").points,
            moved.get("silhouette").unwrap().points
        );

        // Curves that no longer correspond are refused, leaving it as it was.
        let state = s.curves();
        let mut short = moved.clone();
        short.curves[1].1.points.pop();
        assert_eq!(
            s.rebase(&short),
            Err(SketchError::PointCountChanged {
                key: "brow",
                expected: 20,
                got: 19
            })
        );
        let mut missing = moved.clone();
        missing.curves.pop();
        assert_eq!(s.rebase(&missing), Err(SketchError::MissingCurve { key: "brow" }));
        let mut extra = moved.clone();
        extra.curves.push(("nose", circle([1.0, 1.0], 1.0, 3)));
        assert_eq!(s.rebase(&extra), Err(SketchError::UnexpectedCurve { key: "nose" }));
        let mut nan = moved.clone();
        nan.curves[0].1.points[7][1] = f32::NAN;
        assert_eq!(
            s.rebase(&nan),
            Err(SketchError::NonFinitePoint {
                key: "silhouette",
                index: 7
            })
        );
        let mut opened = moved;
        opened.curves[0].1.closed = false;
        assert_eq!(
            s.rebase(&opened),
            Err(SketchError::ClosednessChanged { key: "silhouette" })
        );
        assert_eq!(s.curves(), state);
    }

    #[test]
    fn construction_checks_its_input() {
        let c = curves();
        assert!(matches!(
            Sketch::new(&c, 0.0, H, OPTIONS),
            Err(SketchError::InvalidView { .. })
        ));
        assert!(matches!(
            Sketch::new(&c, W, f32::NAN, OPTIONS),
            Err(SketchError::InvalidView { .. })
        ));
        let bad = SketchOptions {
            eraser_radius: -1.0,
            ..OPTIONS
        };
        assert!(matches!(
            Sketch::new(&c, W, H, bad),
            Err(SketchError::InvalidOptions { .. })
        ));
        let mut dup = c.clone();
        dup.curves.push(dup.curves[0].clone());
        assert_eq!(
            Sketch::new(&dup, W, H, OPTIONS).unwrap_err(),
            SketchError::DuplicateCurve { key: "silhouette" }
        );
        let mut empty = c.clone();
        empty.curves[1].1.points.clear();
        assert_eq!(
            Sketch::new(&empty, W, H, OPTIONS).unwrap_err(),
            SketchError::EmptyCurve { key: "brow" }
        );
        let mut nan = c;
        nan.curves[1].1.points[3][0] = f32::INFINITY;
        assert_eq!(
            Sketch::new(&nan, W, H, OPTIONS).unwrap_err(),
            SketchError::NonFinitePoint { key: "brow", index: 3 }
        );
    }

    #[test]
    fn default_options_scale_with_the_silhouette() {
        let o = SketchOptions::relative_to(&curves());
        assert!((o.eraser_radius - 200.0 * SketchOptions::ERASER_FRACTION).abs() < 1e-3);
        assert!((o.snap_distance - 200.0 * SketchOptions::SNAP_FRACTION).abs() < 1e-3);
        // Without a silhouette (the side view) all curves count.
        let side = FeatureCurves {
            curves: vec![curves().curves[1].clone()],
        };
        assert!((SketchOptions::relative_to(&side).snap_distance - 190.0 * SketchOptions::SNAP_FRACTION).abs() < 1e-3);
        let none = SketchOptions::relative_to(&FeatureCurves { curves: vec![] });
        assert_eq!(
            none,
            SketchOptions {
                eraser_radius: 1.0,
                snap_distance: 2.0
            }
        );
    }

    #[test]
    fn the_real_silhouette_is_erased_and_redrawn() {
        let topo = FaceTopology::bundled().unwrap();
        let level = &topo.refined;
        // The UV layout is a flattened face: good enough as a frontal view.
        let xyz: Vec<[f32; 3]> = level
            .vtx2uv
            .iter()
            .map(|uv| [40.0 + 500.0 * uv[0], 40.0 + 500.0 * uv[1], 0.0])
            .collect();
        let fc = front_curves(level, &xyz);
        let mut s = Sketch::with_default_options(&fc, 580.0, 580.0).unwrap();
        let sil = fc.get("silhouette").unwrap();
        let n = sil.points.len();
        let counts: Vec<usize> = fc.curves.iter().map(|(_, c)| c.points.len()).collect();

        // Erase along a stretch of the silhouette a fifth of the way round.
        let (i0, i1) = (n / 5, n / 5 + n / 10);
        let erase = stroke(Tool::Erase, &sil.points[i0..=i1]);
        let edit = s.apply(&erase).unwrap();
        let gap = erased_indices(&s, "silhouette");
        assert!(edit.changes.iter().any(|c| c.curve == "silhouette"));
        assert!(gap.len() > i1 - i0, "{gap:?}");
        let (before, after) = (gap[0] - 1, gap[gap.len() - 1] + 1);
        // Redraw straight between the neighbours, reversed and a bit off.
        let (a, b) = (sil.points[after], sil.points[before]);
        s.apply(&stroke(Tool::Draw, &line(add(a, [2.0, 2.0]), add(b, [2.0, 2.0]), 25)))
            .unwrap();
        let now = s.curves();
        assert_eq!(now.iter().map(|c| c.points.len()).collect::<Vec<_>>(), counts);
        assert!(!curve(&now, "silhouette").erased.contains(&true));
        for &i in &gap {
            let p = curve(&now, "silhouette").points[i];
            let t = segment_parameter(p, b, a);
            assert!(distance(p, lerp(b, a, t)) < 1e-2, "point {i} off the chord");
        }
    }

    #[test]
    fn random_strokes_keep_the_invariants() {
        let mut rng = Lcg(0x5eed);
        let mut s = sketch();
        let initial = s.curves();
        let counts: Vec<usize> = initial.iter().map(|c| c.points.len()).collect();
        let clamp = |p: [f32; 2]| [p[0].clamp(0.0, W), p[1].clamp(0.0, H)];
        let (mut applied, mut drawn) = (0, 0);
        for _ in 0..400 {
            let curves = s.curves();
            let c = &curves[rng.below(curves.len())];
            let n = c.points.len();
            let roll = rng.next_f32();
            let path: Vec<[f32; 2]> = if roll < 0.45 {
                // An eraser pass near a random point.
                let p = c.points[rng.below(n)];
                let d = [rng.next_f32() * 30.0 - 15.0, rng.next_f32() * 30.0 - 15.0];
                line(p, add(p, d), 1 + rng.below(6))
            } else if roll < 0.8 {
                // A draw between the ends of some gap, with noise and a bend.
                let gap = (0..n).find(|&i| c.erased[i] && !c.erased[(i + n - 1) % n]);
                let (a, b) = match gap {
                    Some(i) => {
                        let j = (i..i + n).map(|j| j % n).find(|&j| !c.erased[j]).unwrap_or(i);
                        (c.points[(i + n - 1) % n], c.points[j])
                    }
                    None => (c.points[rng.below(n)], c.points[rng.below(n)]),
                };
                let jitter =
                    |p: [f32; 2], r: &mut Lcg| add(p, [r.next_f32() * 24.0 - 12.0, r.next_f32() * 24.0 - 12.0]);
                let (a, b) = (jitter(a, &mut rng), jitter(b, &mut rng));
                let mid = jitter(lerp(a, b, 0.5), &mut rng);
                let mut path = line(a, mid, 1 + rng.below(5));
                path.extend(line(mid, b, 1 + rng.below(5)).into_iter().skip(1));
                if rng.next_f32() < 0.5 {
                    path.reverse();
                }
                path
            } else if roll < 0.9 {
                let _ = s.undo();
                continue;
            } else {
                let _ = s.redo();
                continue;
            };
            let tool = if roll < 0.45 { Tool::Erase } else { Tool::Draw };
            let path: Vec<[f32; 2]> = path.into_iter().map(clamp).collect();
            let before = s.curves();
            match s.apply(&stroke(tool, &path)) {
                Ok(edit) => {
                    applied += 1;
                    drawn += usize::from(tool == Tool::Draw);
                    assert_eq!(edit.tool, tool);
                    assert!(!edit.changes.is_empty());
                }
                Err(_) => assert_eq!(s.curves(), before),
            }
            let now = s.curves();
            assert_eq!(now.iter().map(|c| c.points.len()).collect::<Vec<_>>(), counts);
            for c in &now {
                assert!(
                    c.points.iter().all(|p| p[0].is_finite() && p[1].is_finite()),
                    "{}",
                    c.key
                );
                assert_eq!((c.erased.len(), c.drawn.len()), (c.points.len(), c.points.len()));
            }
            let kept: usize = now.iter().map(|c| c.erased.iter().filter(|&&e| !e).count()).sum();
            assert_eq!(s.handles().len(), kept);
        }
        assert!(
            applied > 100 && drawn > 30,
            "too few strokes took effect: {applied} applied, {drawn} draws"
        );
        let last = s.curves();
        let mut undone = 0;
        while s.undo().is_ok() {
            undone += 1;
        }
        assert_eq!(s.curves(), initial);
        for _ in 0..undone {
            s.redo().unwrap();
        }
        assert_eq!(s.curves(), last);
    }
}
