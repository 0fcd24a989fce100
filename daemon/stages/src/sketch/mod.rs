//! sketch (§4.1, Table 1): the fitted mesh's feature curves as 2D polylines,
//! in the frontal view (the photo) and in the side view.

pub mod curves;
pub mod edit;

pub use curves::{FeatureCurves, Polyline, SideView, View, front_curves, side_curves, view_curves, view_vertices};
pub use edit::{
    CurveChange, Edit, EditError, Handle, PenSample, Sketch, SketchCurve, SketchError, SketchOptions, Stroke,
    StrokeError, Tool,
};
