//! The monitor task: owns the `Monitor.Watch` stream, sends each snapshot
//! to the console as an action, and reconnects with exponential back-off
//! when the daemon goes away or restarts.

use std::time::Duration;

use caric_wire::connect::{ConnectError, Target};
use caric_wire::v1::monitor_client::MonitorClient;
use caric_wire::v1::{Snapshot, WatchRequest};
use tokio::sync::mpsc;

use crate::app::Action;

/// Why a watch ended.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    #[error(transparent)]
    Connect(ConnectError),
    // Without the address that ConnectError names: the header shows it.
    #[error("cannot connect")]
    Unreachable(#[source] tonic::transport::Error),
    // Not a source: a Status's own text is a debug dump.
    #[error("{:?}: {}", .0.code(), .0.message())]
    Status(tonic::Status),
    #[error("the daemon ended the stream")]
    Ended,
    #[error("no answer for {0:?}")]
    Stalled(Duration),
}

impl From<ConnectError> for WatchError {
    fn from(e: ConnectError) -> Self {
        match e {
            ConnectError::Connect { source, .. } => WatchError::Unreachable(source),
            e => WatchError::Connect(e),
        }
    }
}

/// Delays between tries: `initial`, doubling up to `max`, back to
/// `initial` once a snapshot arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    pub initial: Duration,
    pub max: Duration,
}

impl Default for Backoff {
    fn default() -> Self {
        Self {
            initial: Duration::from_millis(250),
            max: Duration::from_secs(8),
        }
    }
}

impl Backoff {
    /// The delay before try `attempt` (1 for the first retry).
    pub fn delay(&self, attempt: u32) -> Duration {
        let doublings = attempt.saturating_sub(1).min(31);
        self.initial.saturating_mul(1 << doublings).min(self.max)
    }
}

/// What to watch and how.
#[derive(Debug, Clone)]
pub struct Watch {
    pub target: Target,
    /// Asked of the daemon between snapshots; 0 for its default (1 s).
    pub interval_ms: u32,
    pub backoff: Backoff,
}

/// Snapshot intervals without an answer (a connection, a snapshot) before
/// the daemon counts as gone, one that hangs keeping its connection open;
/// but never under `MIN_STALL`, room for a TLS handshake over a network.
const STALL_INTERVALS: u32 = 5;
const MIN_STALL: Duration = Duration::from_secs(2);

impl Watch {
    /// Watches until `actions`' receiver is dropped.
    pub async fn run(self, actions: mpsc::Sender<Action>) {
        let mut attempt = 0;
        loop {
            let error = tokio::select! {
                error = self.watch_once(&actions, &mut attempt) => error,
                () = actions.closed() => return,
            };
            attempt += 1;
            let retry_in = self.backoff.delay(attempt);
            let disconnected = Action::Disconnected {
                error: report(&error),
                retry_in,
                attempt,
            };
            if actions.send(disconnected).await.is_err() {
                return;
            }
            tokio::select! {
                () = tokio::time::sleep(retry_in) => {}
                () = actions.closed() => return,
            }
        }
    }

    /// One connection: delivers snapshots until it fails; the first one
    /// resets `attempt`.
    async fn watch_once(&self, actions: &mpsc::Sender<Action>, attempt: &mut u32) -> WatchError {
        let interval = Duration::from_millis(if self.interval_ms == 0 {
            1000
        } else {
            self.interval_ms.into()
        });
        let stall = (interval * STALL_INTERVALS).max(MIN_STALL);
        let mut stream = match tokio::time::timeout(stall, self.open()).await {
            Err(_) => return WatchError::Stalled(stall),
            Ok(Err(e)) => return e,
            Ok(Ok(stream)) => stream,
        };
        loop {
            let snapshot = match tokio::time::timeout(stall, stream.message()).await {
                Err(_) => return WatchError::Stalled(stall),
                Ok(Err(status)) => return WatchError::Status(status),
                Ok(Ok(None)) => return WatchError::Ended,
                Ok(Ok(Some(snapshot))) => snapshot,
            };
            *attempt = 0;
            // A closed console ends `run` through `closed()`.
            let _ = actions.send(Action::Snapshot(snapshot)).await;
        }
    }

    async fn open(&self) -> Result<tonic::Streaming<Snapshot>, WatchError> {
        let mut client = MonitorClient::new(self.target.connect().await?);
        let watch = client
            .watch(WatchRequest {
                interval_ms: self.interval_ms,
            })
            .await
            .map_err(WatchError::Status)?;
        Ok(watch.into_inner())
    }
}

/// An error with its causes, `a: b: c`, each cause once (transport errors
/// say little at the top and repeat their source in their own text).
fn report(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(e) = cause {
        let more = e.to_string();
        if !text.ends_with(&more) {
            text = format!("{text}: {more}");
        }
        cause = e.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn back_off_doubles_up_to_its_cap() {
        let b = Backoff::default();
        let delays: Vec<u64> = (1..=8).map(|a| b.delay(a).as_millis() as u64).collect();
        assert_eq!(delays, [250, 500, 1000, 2000, 4000, 8000, 8000, 8000]);
        // No overflow however long the daemon stays away.
        assert_eq!(b.delay(u32::MAX), Duration::from_secs(8));
    }

    #[test]
    fn a_report_names_each_cause_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("connecting: {0}")]
        struct Outer(#[source] Inner);
        #[derive(Debug, thiserror::Error)]
        #[error("transport error")]
        struct Inner(#[source] std::io::Error);
        let refused = std::io::Error::new(std::io::ErrorKind::ConnectionRefused, "connection refused");
        assert_eq!(
            report(&Outer(Inner(refused))),
            "connecting: transport error: connection refused"
        );
    }
}
