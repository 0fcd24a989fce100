//! sketch (§4.1, Table 1): the fitted mesh's feature curves as 2D polylines,
//! in the frontal view (the photo) and in the side view.

pub mod curves;

pub use curves::{FeatureCurves, Polyline, SideView, front_curves, side_curves};
