//! The gRPC services: thin handlers that hand each call to its module.

use caric_wire::v1::caric_server::Caric;
use caric_wire::v1::monitor_server::Monitor;
use caric_wire::v1::{ClientEvent, PhotoChunk, SendReply, SendRequest, ServerEvent, Snapshot, SynthesisProgress, SynthesizeRequest, Uploaded, WatchRequest};
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};
use tracing::Instrument;

use crate::draw::{self, DrawLimits};
use crate::error::CallError;
use crate::hub::Hub;

pub struct CaricService {
    pub hub: Hub,
    pub limits: DrawLimits,
}

#[tonic::async_trait]
impl Caric for CaricService {
    type DrawStream = ReceiverStream<Result<ServerEvent, Status>>;

    async fn draw(&self, request: Request<Streaming<ClientEvent>>) -> Result<Response<Self::DrawStream>, Status> {
        let peer = request.remote_addr();
        // Bounded: a client that stops reading stops its own stream.
        let (tx, rx) = mpsc::channel(16);
        let span = tracing::info_span!("draw", ?peer);
        tokio::spawn(draw::serve(self.hub.clone(), self.limits, request.into_inner(), tx).instrument(span));
        Ok(Response::new(ReceiverStream::new(rx)))
    }

    type AttachStream = ReceiverStream<Result<ServerEvent, Status>>;

    async fn attach(&self, _: Request<ClientEvent>) -> Result<Response<Self::AttachStream>, Status> {
        Err(CallError::Unimplemented("Attach").into())
    }

    async fn send(&self, _: Request<SendRequest>) -> Result<Response<SendReply>, Status> {
        Err(CallError::Unimplemented("Send").into())
    }

    async fn upload(&self, _: Request<Streaming<PhotoChunk>>) -> Result<Response<Uploaded>, Status> {
        Err(CallError::Unimplemented("photo uploads").into())
    }

    type SynthesizeStream = ReceiverStream<Result<SynthesisProgress, Status>>;

    async fn synthesize(&self, _: Request<SynthesizeRequest>) -> Result<Response<Self::SynthesizeStream>, Status> {
        Err(CallError::Unimplemented("synthesis").into())
    }
}

pub struct MonitorService;

#[tonic::async_trait]
impl Monitor for MonitorService {
    type WatchStream = ReceiverStream<Result<Snapshot, Status>>;

    async fn watch(&self, _: Request<WatchRequest>) -> Result<Response<Self::WatchStream>, Status> {
        Err(CallError::Unimplemented("the monitor stream").into())
    }
}
