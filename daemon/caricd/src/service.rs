//! The gRPC services: thin handlers that check a call's fields, hand it to
//! the hub (or `draw` for a stream), and write what comes back.

use std::time::{Duration, Instant};

use caric_wire::v1::caric_server::Caric;
use caric_wire::v1::monitor_server::Monitor;
use caric_wire::v1::{
    Chunk, ClientEvent, ImageFormat, PhotoChunk, SendReply, SendRequest, ServerEvent, Size, Snapshot, StageTiming,
    SynthesisDone, SynthesisProgress, SynthesizeRequest, Uploaded, WatchRequest, synthesis_progress,
};
use sha2::{Digest, Sha256};
use tokio::sync::mpsc;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};
use tracing::Instrument;

use crate::draw::{self, DrawLimits};
use crate::error::CallError;
use crate::hub::{Hub, SynthesisEvent};
use crate::key::Key;
use crate::pipeline::{PictureFormat, Pipeline};

/// Answers waiting for a slow client before its preview frames are
/// dropped.
const DRAW_OUTBOX: usize = 4;
/// Events a Send may queue ahead of the session.
const MAILBOX: usize = 1024;
/// Picture and mesh chunks: well under any message limit.
const CHUNK_BYTES: usize = 1 << 20;

pub struct CaricService {
    pub hub: Hub,
    pub pipeline: std::sync::Arc<Pipeline>,
    pub limits: DrawLimits,
    pub max_upload_bytes: u64,
    /// One permit an upload being received (and checked), of
    /// `max_concurrent_uploads`.
    pub uploads: std::sync::Arc<tokio::sync::Semaphore>,
    pub max_concurrent_uploads: usize,
    /// An upload that sends no chunk for this long is ended.
    pub upload_chunk_timeout: Duration,
}

#[tonic::async_trait]
impl Caric for CaricService {
    type DrawStream = ReceiverStream<Result<ServerEvent, Status>>;

    async fn draw(&self, request: Request<Streaming<ClientEvent>>) -> Result<Response<Self::DrawStream>, Status> {
        let peer = peer(&request);
        let (tx, rx) = mpsc::channel(DRAW_OUTBOX);
        let span = tracing::info_span!("draw", %peer);
        tokio::spawn(draw::serve(self.hub.clone(), self.limits, peer, request.into_inner(), None, tx).instrument(span));
        Ok(Response::new(ReceiverStream::new(rx)))
    }

    type AttachStream = ReceiverStream<Result<ServerEvent, Status>>;

    async fn attach(&self, request: Request<ClientEvent>) -> Result<Response<Self::AttachStream>, Status> {
        let peer = peer(&request);
        let (mailbox, events) = mpsc::channel(MAILBOX);
        mailbox
            .try_send(request.into_inner())
            .map_err(|_| CallError::Internal("a new mailbox is full".into()))?;
        let (tx, rx) = mpsc::channel(DRAW_OUTBOX);
        let span = tracing::info_span!("attach", %peer);
        let inbound = ReceiverStream::new(events).map(Ok);
        tokio::spawn(draw::serve(self.hub.clone(), self.limits, peer, inbound, Some(mailbox), tx).instrument(span));
        Ok(Response::new(ReceiverStream::new(rx)))
    }

    async fn send(&self, request: Request<SendRequest>) -> Result<Response<SendReply>, Status> {
        let r = request.into_inner();
        let (id, token) = keys(&r.session_id, &r.token)?;
        self.hub.deliver(id, token, r.first_event_index, r.events).await?;
        Ok(Response::new(SendReply {}))
    }

    async fn upload(&self, request: Request<Streaming<PhotoChunk>>) -> Result<Response<Uploaded>, Status> {
        let _permit = self.uploads.clone().try_acquire_owned().map_err(|_| {
            CallError::Limit(format!(
                "{} uploads are being received, the most this daemon takes at once: try again shortly",
                self.max_concurrent_uploads
            ))
        })?;
        let mut chunks = request.into_inner();
        let mut photo = Vec::new();
        let mut total = None;
        let timeout = self.upload_chunk_timeout;
        let stalled = |_| Status::deadline_exceeded(format!("no chunk of the upload for {} s", timeout.as_secs()));
        while let Some(chunk) = tokio::time::timeout(timeout, chunks.message())
            .await
            .map_err(stalled)??
        {
            let expected = *total.get_or_insert(chunk.total_bytes);
            if expected > self.max_upload_bytes {
                return Err(CallError::Limit(format!(
                    "a photo of {expected} bytes: uploads take at most {}",
                    self.max_upload_bytes
                ))
                .into());
            }
            if photo.len() as u64 + chunk.data.len() as u64 > expected {
                return Err(
                    CallError::BadRequest(format!("more bytes than the {expected} the first chunk announced")).into(),
                );
            }
            photo.extend_from_slice(&chunk.data);
        }
        if total != Some(photo.len() as u64) {
            return Err(CallError::BadRequest(format!(
                "{} bytes came, {} were announced",
                photo.len(),
                total.unwrap_or(0)
            ))
            .into());
        }
        let pipeline = self.pipeline.clone();
        let (photo, sha256, size) = tokio::task::spawn_blocking(move || {
            let size = pipeline.check_photo(&photo)?;
            let sha256: String = Sha256::digest(&photo).iter().map(|b| format!("{b:02x}")).collect();
            Ok::<_, CallError>((photo, sha256, size))
        })
        .await
        .map_err(|e| CallError::Internal(e.to_string()))??;
        let u = self.hub.upload(photo, sha256, size).await?;
        Ok(Response::new(Uploaded {
            photo_id: u.id.to_string(),
            sha256: u.sha256,
            photo_size: Some(Size {
                width: u.width,
                height: u.height,
            }),
        }))
    }

    type SynthesizeStream = ReceiverStream<Result<SynthesisProgress, Status>>;

    async fn synthesize(
        &self,
        request: Request<SynthesizeRequest>,
    ) -> Result<Response<Self::SynthesizeStream>, Status> {
        let r = request.into_inner();
        let (id, token) = keys(&r.session_id, &r.token)?;
        let format = match ImageFormat::try_from(r.format) {
            Ok(ImageFormat::Png | ImageFormat::Unspecified) => PictureFormat::Png,
            Ok(ImageFormat::Jpeg) => PictureFormat::Jpeg,
            Err(_) => {
                return Err(
                    CallError::BadRequest(format!("image format {} is not PNG (1) or JPEG (2)", r.format)).into(),
                );
            }
        };
        let (sink, events) = mpsc::channel(16);
        let started = Instant::now();
        self.hub.synthesize(id, token, format, r.include_mesh, sink).await?;
        let (tx, rx) = mpsc::channel(4);
        tokio::spawn(
            send_synthesis(events, tx, format, started).instrument(tracing::info_span!("synthesize", session = ?id)),
        );
        Ok(Response::new(ReceiverStream::new(rx)))
    }
}

/// Forwards a synthesis's progress, then its picture and mesh in chunks.
/// Returning early (the client left) drops `events`, which cancels the
/// synthesis at its next stage.
async fn send_synthesis(
    mut events: mpsc::Receiver<SynthesisEvent>,
    tx: mpsc::Sender<Result<SynthesisProgress, Status>>,
    format: PictureFormat,
    started: Instant,
) {
    use synthesis_progress::Progress;
    let send = |p: Progress| tx.send(Ok(SynthesisProgress { progress: Some(p) }));
    while let Some(event) = events.recv().await {
        match event {
            SynthesisEvent::StageDone(stage, took) => {
                if send(Progress::StageDone(StageTiming {
                    stage: stage.name().into(),
                    ms: took.as_secs_f64() * 1e3,
                }))
                .await
                .is_err()
                {
                    return;
                }
            }
            SynthesisEvent::Finished(Err(refusal)) => {
                let _ = tx.send(Err(CallError::from(refusal).into())).await;
                return;
            }
            SynthesisEvent::Finished(Ok(s)) => {
                for (chunk, picture) in chunks(&s.picture).map(|c| (c, true)).chain(
                    s.mesh
                        .as_deref()
                        .into_iter()
                        .flat_map(|m| chunks(m.as_bytes()))
                        .map(|c| (c, false)),
                ) {
                    let p = if picture {
                        Progress::Picture(chunk)
                    } else {
                        Progress::Mesh(chunk)
                    };
                    if send(p).await.is_err() {
                        return;
                    }
                }
                let format = match format {
                    PictureFormat::Png => ImageFormat::Png,
                    PictureFormat::Jpeg => ImageFormat::Jpeg,
                };
                let done = SynthesisDone {
                    picture_size: Some(Size {
                        width: s.width,
                        height: s.height,
                    }),
                    format: format.into(),
                    total_ms: started.elapsed().as_secs_f64() * 1e3,
                };
                let _ = send(Progress::Done(done)).await;
                return;
            }
        }
    }
    // The work ended without a result: it panicked, and the hub has said so.
    let _ = tx
        .send(Err(CallError::Internal(
            "the synthesis failed; the session is lost".into(),
        )
        .into()))
        .await;
}

fn chunks(bytes: &[u8]) -> impl Iterator<Item = Chunk> + '_ {
    let total_bytes = bytes.len() as u64;
    bytes.chunks(CHUNK_BYTES).enumerate().map(move |(i, data)| Chunk {
        offset: (i * CHUNK_BYTES) as u64,
        total_bytes,
        data: data.to_vec(),
    })
}

pub struct MonitorService {
    pub hub: Hub,
}

/// Snapshots are at most this frequent.
const MIN_WATCH_INTERVAL: Duration = Duration::from_millis(50);

#[tonic::async_trait]
impl Monitor for MonitorService {
    type WatchStream = ReceiverStream<Result<Snapshot, Status>>;

    async fn watch(&self, request: Request<WatchRequest>) -> Result<Response<Self::WatchStream>, Status> {
        let interval = match request.into_inner().interval_ms {
            0 => Duration::from_secs(1),
            ms => Duration::from_millis(ms.into()).max(MIN_WATCH_INTERVAL),
        };
        let hub = self.hub.clone();
        let (tx, rx) = mpsc::channel(2);
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(interval);
            let mut last: Option<(Instant, u64)> = None;
            loop {
                tick.tick().await;
                let Ok((mut snapshot, events)) = hub.snapshot().await else {
                    return;
                };
                let now = Instant::now();
                if let Some((then, before)) = last {
                    snapshot.events_per_second = (events - before) as f64 / (now - then).as_secs_f64();
                }
                last = Some((now, events));
                if tx.send(Ok(snapshot)).await.is_err() {
                    return;
                }
            }
        });
        Ok(Response::new(ReceiverStream::new(rx)))
    }
}

fn keys(session_id: &str, token: &str) -> Result<(Key, Key), CallError> {
    Key::parse(session_id)
        .zip(Key::parse(token))
        .ok_or(CallError::NoSession)
}

fn peer<T>(request: &Request<T>) -> String {
    request
        .remote_addr()
        .map_or_else(|| "unknown".into(), |a| a.to_string())
}
