//! caricd, the caricshop daemon: drawing sessions over gRPC streaming
//! (`caricshop.v1.Caric/Draw`, or Attach and Send for browsers), the final
//! synthesis, uploads and the Monitor stream, with grpc.health.v1, server
//! reflection, gRPC-Web and the tablet page on one port.
//!
//! Layout: `service` (thin gRPC handlers) → `draw` (one stream: checks at
//! the edge, stroke assembly, answers in order) → `hub` (the one task owning
//! the sessions, driven by typed messages from each source; `stats` for the
//! console, `uploads` for the photos kept by Upload) → `live` (a session's
//! pipeline state with its journal: apply → journal → exaggerate, and the
//! replay at start) → `pipeline` (shapeRec and the session's stages, on
//! blocking threads; it only computes) and `journal` (what a restart
//! restores; it only writes and reads). `listen` caps the connections,
//! `auth` holds the token and TLS; `error` maps every error to its wire
//! answer.

mod auth;
pub mod config;
mod convert;
mod draw;
mod error;
mod hub;
mod journal;
mod key;
mod listen;
mod live;
mod pipeline;
mod preview;
mod service;
mod stats;
mod uploads;
mod web;

use std::sync::Arc;
use std::time::Duration;

use caric_wire::v1::caric_server::CaricServer;
use caric_wire::v1::monitor_server::MonitorServer;
use tokio::net::TcpListener;

pub use auth::SecurityError;
pub use config::Config;
pub use journal::JournalError;
pub use pipeline::PipelineError;

use crate::auth::Bearer;
use crate::draw::DrawLimits;
use crate::hub::{Hub, HubLimits, RestoredSession};
use crate::journal::Journal;
use crate::key::Key;
use crate::pipeline::Pipeline;
use crate::service::{CaricService, MonitorService};

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("loading the models: {0}")]
    Pipeline(#[from] PipelineError),
    #[error("loading the models: {0}")]
    Load(#[from] tokio::task::JoinError),
    #[error(transparent)]
    Security(#[from] SecurityError),
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error("server reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    #[error("the tablet page's photo {path}: {source}")]
    Photo {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Transport(#[from] tonic::transport::Error),
    #[error("the listener's address: {0}")]
    Address(std::io::Error),
}

/// HTTP/2 flow-control window of a stream, bytes: a few preview frames.
const PREVIEW_WINDOW: u32 = 1 << 20;
/// A tablet that vanished (no TCP close) is noticed within about a minute,
/// its session left to be resumed.
const KEEPALIVE: Duration = Duration::from_secs(30);

/// Loads the models, restores the journalled sessions, then serves on
/// `listener` until the transport fails.
pub async fn serve(listener: TcpListener, config: Config) -> Result<(), ServeError> {
    let addr = listener.local_addr().map_err(ServeError::Address)?;
    let config = auth::read_token_file(config)?;
    let tls = auth::tls(&config, addr)?;
    let bearer = Bearer::new(&config)?;
    let journal = Journal::open(&config.journal)?;
    let (pipeline, restored) = {
        let config = config.clone();
        let journal = journal.clone();
        tokio::task::spawn_blocking(move || {
            let pipeline = Pipeline::load(&config)?;
            let restored = restore(&pipeline, &journal)?;
            let serving = restored.0.iter().map(|r| r.id).collect();
            journal.remove_set_aside_and_log(&serving, config.set_aside_retention());
            Ok::<_, ServeError>((pipeline, restored))
        })
        .await??
    };
    let pipeline = Arc::new(pipeline);
    let limits = HubLimits {
        max_sessions: config.max_sessions,
        idle_timeout: config.idle_timeout(),
        detach_grace: config.detach_grace(),
        max_syntheses: config.max_syntheses,
        set_aside_retention: config.set_aside_retention(),
        memory_budget: config.memory_budget_mib << 20,
        max_stored_photo_bytes: config.max_stored_photos_mib << 20,
    };
    let (restored, set_aside) = restored;
    let (hub, hub_task) = Hub::spawn(pipeline.clone(), journal, limits, restored, set_aside);
    let limits = DrawLimits {
        max_events: config.max_events_per_stream,
        max_stroke_samples: config.max_stroke_samples,
        idle_timeout: config.idle_timeout(),
    };
    let size = config.max_message_bytes;
    let caric = CaricService {
        hub: hub.clone(),
        pipeline,
        limits,
        max_upload_bytes: config.max_upload_bytes,
        uploads: Arc::new(tokio::sync::Semaphore::new(config.max_concurrent_uploads)),
        max_concurrent_uploads: config.max_concurrent_uploads,
        upload_chunk_timeout: Duration::from_secs(config.upload_chunk_timeout_s),
    };
    let caric = CaricServer::new(caric)
        .max_decoding_message_size(size)
        .max_encoding_message_size(size);
    let monitor = MonitorServer::new(MonitorService { hub: hub.clone() });
    let (health, health_service) = tonic_health::server::health_reporter();
    health.set_serving::<CaricServer<CaricService>>().await;
    health.set_serving::<MonitorServer<MonitorService>>().await;
    tokio::spawn(not_serving_once_stopped(hub_task, health));
    // Both reflection versions: stock clients (grpcio-reflection, older
    // grpcurl) still speak v1alpha.
    let reflection = || {
        tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(caric_wire::v1::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
    };
    let (reflection, reflection_v1alpha) = (reflection().build_v1()?, reflection().build_v1alpha()?);
    let default_photo = match &config.photo {
        None => None,
        Some(path) => Some(
            std::fs::read(path)
                .map_err(|source| ServeError::Photo {
                    path: path.clone(),
                    source,
                })?
                .into(),
        ),
    };
    tracing::info!(
        %addr,
        tls = tls.is_some(),
        token = config.token.is_some(),
        caricinfer = if config.naive { "naive" } else { "caricnet" },
        "serving caricshop.v1"
    );
    // Health stays open to load balancers; everything else wants the token.
    let mut grpc = tonic::service::Routes::builder();
    grpc.add_service(health_service)
        .add_service(tonic::service::interceptor::InterceptedService::new(
            reflection,
            bearer.clone(),
        ))
        .add_service(tonic::service::interceptor::InterceptedService::new(
            reflection_v1alpha,
            bearer.clone(),
        ))
        .add_service(tonic::service::interceptor::InterceptedService::new(
            caric,
            bearer.clone(),
        ))
        .add_service(tonic::service::interceptor::InterceptedService::new(
            monitor,
            bearer.clone(),
        ));
    // One port for tablets: gRPC, gRPC-Web (HTTP/1.1, for browsers) and
    // the tablet page itself. gRPC-Web's layer answers any other HTTP/1.1
    // request with 400, so it wraps the gRPC routes only.
    let grpc = grpc.routes().into_axum_router().layer(tonic_web::GrpcWebLayer::new());
    let routes = tonic::service::Routes::from(grpc.merge(web::router(default_photo, bearer)));
    // A preview frame fits the stream's flow-control window without
    // waiting for the client's window update.
    let incoming = listen::incoming(listener, config.max_connections);
    let mut server = tonic::transport::Server::builder();
    if let Some(tls) = tls {
        server = server.tls_config(tls)?;
    }
    server
        .max_concurrent_streams(config.max_streams_per_connection)
        .initial_stream_window_size(PREVIEW_WINDOW)
        .initial_connection_window_size(2 * PREVIEW_WINDOW)
        .http2_keepalive_interval(Some(KEEPALIVE))
        .http2_keepalive_timeout(Some(KEEPALIVE))
        .accept_http1(true)
        .add_routes(routes)
        .serve_with_incoming(incoming)
        .await?;
    Ok(())
}

/// Health says NOT_SERVING (for the daemon and each service) once the hub
/// has stopped: every call would fail, so load balancers should look
/// elsewhere.
async fn not_serving_once_stopped(hub_task: tokio::task::JoinHandle<()>, health: tonic_health::server::HealthReporter) {
    match hub_task.await {
        Err(e) if e.is_panic() => tracing::error!("the session hub panicked: health is NOT_SERVING"),
        _ => tracing::info!("the session hub stopped: health is NOT_SERVING"),
    }
    health
        .set_service_status("", tonic_health::ServingStatus::NotServing)
        .await;
    health.set_not_serving::<CaricServer<CaricService>>().await;
    health.set_not_serving::<MonitorServer<MonitorService>>().await;
}

/// The journalled sessions, each restored on its own: one whose journal
/// does not read, or whose replay fails or panics, is set aside (its
/// journal kept, the reason logged) and the rest serve. Also how many were
/// set aside.
fn restore(pipeline: &Pipeline, journal: &Journal) -> Result<(Vec<RestoredSession>, u64), JournalError> {
    let (sessions, unreadable) = journal.restore_all()?;
    let mut set_aside = unreadable.len() as u64;
    for e in unreadable {
        tracing::error!("set aside: {e}");
    }
    let mut restored = Vec::new();
    for r in sessions {
        let Some(token) = Key::parse(&r.meta.token) else {
            tracing::error!(session = ?r.id, "set aside: its journal's token is not 32 hex digits");
            set_aside += 1;
            continue;
        };
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| live::restore(pipeline, &r))) {
            Ok(Ok((draw, face))) => {
                tracing::info!(session = ?r.id, edits = r.journal.count(), "restored");
                restored.push(RestoredSession {
                    id: r.id,
                    token,
                    draw,
                    face,
                    journal: r.journal,
                });
            }
            Ok(Err(e)) => {
                tracing::error!(session = ?r.id, "set aside: its replay failed: {e}");
                set_aside += 1;
            }
            Err(_) => {
                tracing::error!(session = ?r.id, "set aside: its replay panicked");
                set_aside += 1;
            }
        }
    }
    Ok((restored, set_aside))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic_health::pb::health_server::Health;
    use tonic_health::pb::{HealthCheckRequest, health_check_response::ServingStatus};

    #[tokio::test]
    async fn health_says_not_serving_once_the_hub_has_stopped() {
        let health = tonic_health::server::HealthReporter::new();
        let service = tonic_health::server::HealthService::from_health_reporter(health.clone());
        health.set_serving::<CaricServer<CaricService>>().await;
        let status = |name: &str| {
            let request = tonic::Request::new(HealthCheckRequest { service: name.into() });
            let service = &service;
            async move { service.check(request).await.unwrap().into_inner().status() }
        };
        assert_eq!(status("caricshop.v1.Caric").await, ServingStatus::Serving);
        let panicking = tokio::spawn(async { panic!("a hub that panics") });
        tokio::time::timeout(Duration::from_secs(5), not_serving_once_stopped(panicking, health))
            .await
            .unwrap();
        for name in ["", "caricshop.v1.Caric", "caricshop.v1.Monitor"] {
            assert_eq!(status(name).await, ServingStatus::NotServing, "{name:?}");
        }
    }
}
