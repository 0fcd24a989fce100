//! The pipeline work of a drawing session, run on blocking threads: opening
//! a photo (decode, shapeRec, the face's session) and applying an event.
//! Models are loaded once; shapeRec instances are pooled, since each holds
//! its own ONNX sessions and runs one photo at a time.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use std::time::Instant;

use caric_imaging::image::codecs::jpeg::JpegEncoder;
use caric_imaging::{Plane, PhotoLimits, decode_photo};
use caric_stages::caric_infer::{CaricNet, CaricNetContext, Exaggeration};
use caric_stages::session::{Session, SessionEvent, StageTimings};
use caric_stages::sketch::{FeatureCurves, View};
use caric_stages::{FaceTopology, ShapeRec, ShapeRecError, ShapeRecOptions};

use crate::config::Config;
use crate::error::Refusal;

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("shapeRec: {0}")]
    ShapeRec(#[from] ShapeRecError),
    #[error("caricNet {path}: {message}")]
    CaricNet { path: PathBuf, message: String },
    #[error("average face: {0}")]
    AverageFace(String),
}

/// A session's photo and face, as the client learns them on open.
pub struct OpenedFace {
    pub width: u32,
    pub height: u32,
    /// Every face found: `[x_min, y_min, x_max, y_max]` and the detector's
    /// score.
    pub faces: Vec<([f32; 4], f32)>,
}

/// M_c's curves in both views after an event, the preview frame, and what
/// they took.
pub struct Update {
    pub front: FeatureCurves,
    pub side: FeatureCurves,
    pub timings: StageTimings,
    /// JPEG at the size the client asked for, and what it took; empty and
    /// `None` when it asked for none.
    pub preview_jpeg: Vec<u8>,
    pub preview_ms: Option<f64>,
}

/// A drawing session with the photo its previews are warped from.
pub struct DrawSession {
    pub session: Session,
    photo: Plane<[f32; 3]>,
    /// The client's display size, if it wants previews.
    preview: Option<(usize, usize)>,
}

/// The largest preview side served: a display, not a print.
pub const MAX_PREVIEW_SIDE: u32 = 4096;
/// JPEG quality of the previews.
const PREVIEW_QUALITY: u8 = 85;

pub struct Pipeline {
    limits: PhotoLimits,
    topology: Arc<FaceTopology>,
    shape_recs: Mutex<Vec<ShapeRec>>,
    /// caricNet's model and what its sessions share; `None` for naiveDeform.
    caricnet: Option<(PathBuf, Arc<CaricNetContext>)>,
}

impl Pipeline {
    /// Loads the models (checking caricNet's loads), so a bad model fails
    /// the daemon's start rather than its first session.
    pub fn load(config: &Config) -> Result<Self, PipelineError> {
        let shape_rec = ShapeRec::new(ShapeRecOptions::default())?;
        let topology = shape_rec.topology().clone();
        let caricnet = if config.naive {
            None
        } else {
            load_caricnet(&config.caricnet)?;
            let context = CaricNetContext::bundled(&topology).map_err(PipelineError::AverageFace)?;
            Some((config.caricnet.clone(), Arc::new(context)))
        };
        let limits = PhotoLimits { max_pixels: config.max_photo_pixels, ..PhotoLimits::default() };
        Ok(Self { limits, topology, shape_recs: Mutex::new(vec![shape_rec]), caricnet })
    }

    /// Decodes `photo` (an encoded image), fits its faces and opens a
    /// session on face `face_index`, its curves drawn; previews at
    /// `preview` (width, height) after every event, if given.
    pub fn open(&self, photo: &[u8], face_index: u32, preview: Option<(u32, u32)>) -> Result<(Box<DrawSession>, OpenedFace, Update), Refusal> {
        if let Some((w, h)) = preview
            && (w == 0 || h == 0 || w > MAX_PREVIEW_SIDE || h > MAX_PREVIEW_SIDE)
        {
            return Err(Refusal::BadEvent(format!("preview size {w}×{h}: each side must be 1 to {MAX_PREVIEW_SIDE}")));
        }
        let image = decode_photo(photo, self.limits)?;
        let mut fits = {
            let pooled = self.shape_recs.lock().map_err(|_| Refusal::Internal("the shapeRec pool is poisoned".into()))?.pop();
            let mut shape_rec = match pooled {
                Some(s) => s,
                None => ShapeRec::new(ShapeRecOptions::default())?,
            };
            let fits = shape_rec.run(&image);
            if let Ok(mut pool) = self.shape_recs.lock() {
                pool.push(shape_rec);
            }
            fits?
        };
        if fits.is_empty() {
            return Err(Refusal::NoFace);
        }
        let faces = fits.iter().map(|f| (f.detection.bbox, f.detection.score)).collect();
        let count = fits.len();
        let fit = usize::try_from(face_index)
            .ok()
            .filter(|&i| i < count)
            .map(|i| fits.swap_remove(i))
            .ok_or(Refusal::NoSuchFace { index: face_index, count })?;
        let exaggeration = match &self.caricnet {
            None => Exaggeration::NaiveDeform,
            Some((path, context)) => {
                let net = load_caricnet(path).map_err(|e| Refusal::Internal(e.to_string()))?;
                Exaggeration::caricnet(net, context.clone(), &fit)
            }
        };
        let session = Session::new(self.topology.clone(), fit, image.width(), image.height(), exaggeration)?;
        let opened = OpenedFace { width: image.width(), height: image.height(), faces };
        let preview = preview.map(|(w, h)| (w as usize, h as usize));
        let mut draw = Box::new(DrawSession { session, photo: Plane::from_rgb(&image), preview });
        let update = update(&mut draw)?;
        Ok((draw, opened, update))
    }
}

/// Applies `event`; a refused event leaves `session` as it was.
pub fn apply(draw: &mut DrawSession, event: &SessionEvent) -> Result<Update, Refusal> {
    draw.session.apply(event)?;
    update(draw)
}

fn update(draw: &mut DrawSession) -> Result<Update, Refusal> {
    let t = Instant::now();
    let preview_jpeg = match draw.preview {
        None => Vec::new(),
        Some((w, h)) => {
            let frame = draw.session.preview(&draw.photo, w, h)?.to_rgb();
            let mut jpeg = Vec::new();
            JpegEncoder::new_with_quality(&mut jpeg, PREVIEW_QUALITY)
                .encode_image(&frame)
                .map_err(|e| Refusal::Internal(format!("preview JPEG: {e}")))?;
            jpeg
        }
    };
    let s = &draw.session;
    Ok(Update {
        front: s.curves(View::Front),
        side: s.curves(View::Side),
        timings: s.timings(),
        preview_jpeg,
        preview_ms: draw.preview.map(|_| t.elapsed().as_secs_f64() * 1e3),
    })
}

fn load_caricnet(path: &std::path::Path) -> Result<CaricNet, PipelineError> {
    CaricNet::load(path).map_err(|e| PipelineError::CaricNet { path: path.to_path_buf(), message: e.to_string() })
}
