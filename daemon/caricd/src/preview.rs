//! What a client asked its previews as: the size it shows them at, whether
//! the daemon draws them (JPEG) or sends the warp for the client to draw,
//! and whether it draws the 3D face too. The hub passes it along, the journal keeps it for a restart, the
//! pipeline makes what it asks for.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewRequest {
    pub width: u32,
    pub height: u32,
    pub kind: PreviewKind,
    /// Also the face mesh once and M_c's vertices with every answer.
    pub mesh: bool,
    /// JPEG previews of this part of the photo, `[x0, y0, x1, y1]` photo
    /// px (`None`: all of it).
    pub region: Option<[f32; 4]>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PreviewKind {
    /// The photo warped and encoded at the size.
    #[default]
    Jpeg,
    /// 3dWarping's field only (`caric_stages::warping_3d::WarpField`).
    WarpField,
}

impl PreviewKind {
    pub fn is_jpeg(&self) -> bool {
        *self == PreviewKind::Jpeg
    }
}
