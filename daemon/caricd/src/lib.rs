//! caricd, the caricshop daemon: drawing sessions over gRPC streaming
//! (`caricshop.v1.Caric/Draw`), with grpc.health.v1 and server reflection.
//!
//! Layout: `service` (thin gRPC handlers) → `draw` (one stream: checks at
//! the edge, stroke assembly) → `hub` (the one task owning the sessions,
//! driven by commands) → `pipeline` (shapeRec and the session's stages, on
//! blocking threads). `error` maps every error to its wire answer.

pub mod config;
mod convert;
mod draw;
mod error;
mod hub;
mod pipeline;
mod service;
mod web;

use std::sync::Arc;

use caric_wire::v1::caric_server::CaricServer;
use caric_wire::v1::monitor_server::MonitorServer;
use tokio::net::TcpListener;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::TcpListenerStream;

pub use config::Config;
pub use pipeline::PipelineError;

use crate::draw::DrawLimits;
use crate::hub::Hub;
use crate::pipeline::Pipeline;
use crate::service::{CaricService, MonitorService};

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("loading the models: {0}")]
    Pipeline(#[from] PipelineError),
    #[error("loading the models: {0}")]
    Load(#[from] tokio::task::JoinError),
    #[error("server reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
    #[error("the tablet page's photo {path}: {source}")]
    Photo { path: std::path::PathBuf, source: std::io::Error },
    #[error("{0}")]
    Transport(#[from] tonic::transport::Error),
}

/// HTTP/2 flow-control window of a stream, bytes: a few preview frames.
const PREVIEW_WINDOW: u32 = 1 << 20;

/// Loads the models, then serves on `listener` until the transport fails.
pub async fn serve(listener: TcpListener, config: Config) -> Result<(), ServeError> {
    let pipeline = {
        let config = config.clone();
        tokio::task::spawn_blocking(move || Pipeline::load(&config)).await??
    };
    let hub = Hub::spawn(Arc::new(pipeline), config.max_sessions);
    let limits = DrawLimits {
        max_events: config.max_events_per_session,
        max_stroke_samples: config.max_stroke_samples,
        idle_timeout: config.idle_timeout(),
    };
    let size = config.max_message_bytes;
    let caric = CaricServer::new(CaricService { hub, limits }).max_decoding_message_size(size).max_encoding_message_size(size);
    let monitor = MonitorServer::new(MonitorService);
    let (health, health_service) = tonic_health::server::health_reporter();
    health.set_serving::<CaricServer<CaricService>>().await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(caric_wire::v1::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    if let Ok(addr) = listener.local_addr() {
        tracing::info!(%addr, caricinfer = if config.naive { "naive" } else { "caricnet" }, "serving caricshop.v1");
    }
    // Answers go out at once (no Nagle wait behind a delayed ACK), and a
    // preview frame fits the stream's flow-control window without waiting
    // for the client's window update.
    let incoming = TcpListenerStream::new(listener).map(|s| s.and_then(|s| s.set_nodelay(true).map(|()| s)));
    let default_photo = match &config.photo {
        None => None,
        Some(path) => Some(std::fs::read(path).map_err(|source| ServeError::Photo { path: path.clone(), source })?.into()),
    };
    let mut grpc = tonic::service::Routes::builder();
    grpc.add_service(health_service).add_service(reflection).add_service(caric).add_service(monitor);
    // One port for tablets: gRPC, gRPC-Web (HTTP/1.1, for browsers) and
    // the tablet page itself.
    let routes = tonic::service::Routes::from(grpc.routes().into_axum_router().merge(web::router(default_photo)));
    tonic::transport::Server::builder()
        .initial_stream_window_size(PREVIEW_WINDOW)
        .initial_connection_window_size(2 * PREVIEW_WINDOW)
        .accept_http1(true)
        .layer(tonic_web::GrpcWebLayer::new())
        .add_routes(routes)
        .serve_with_incoming(incoming)
        .await?;
    Ok(())
}
