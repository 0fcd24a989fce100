//! The monitor task against an in-process fake `Monitor`: it sends the
//! bearer token, delivers snapshots, reports the daemon's going away with
//! growing retry delays, and comes back when a daemon is on the port again.

use std::time::Duration;

use caric_tui::app::Action;
use caric_tui::monitor::{Backoff, Watch};
use caric_wire::connect::Target;
use caric_wire::v1::monitor_server::{Monitor, MonitorServer};
use caric_wire::v1::{Snapshot, WatchRequest};
use tokio::net::TcpListener;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio_stream::wrappers::{ReceiverStream, TcpListenerStream};
use tonic::{Request, Response, Status};

const TOKEN: &str = "s3cret";

/// Streams snapshots every `interval_ms` to callers with the token, each
/// marked with this server's `uptime_s`, until `stop` says so; a `hung`
/// one keeps the stream open and sends nothing.
struct FakeMonitor {
    uptime_s: f64,
    hung: bool,
    stop: watch::Receiver<bool>,
}

#[tonic::async_trait]
impl Monitor for FakeMonitor {
    type WatchStream = ReceiverStream<Result<Snapshot, Status>>;

    async fn watch(&self, request: Request<WatchRequest>) -> Result<Response<Self::WatchStream>, Status> {
        let bearer = request.metadata().get("authorization").and_then(|v| v.to_str().ok());
        if bearer != Some(&format!("Bearer {TOKEN}")) {
            return Err(Status::unauthenticated("a bearer token is required"));
        }
        let interval = Duration::from_millis(request.get_ref().interval_ms.into());
        let (tx, rx) = mpsc::channel(4);
        let (uptime_s, hung, mut stop) = (self.uptime_s, self.hung, self.stop.clone());
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(interval);
            loop {
                tokio::select! {
                    _ = tick.tick(), if !hung => {
                        if tx.send(Ok(Snapshot { uptime_s, ..Snapshot::default() })).await.is_err() {
                            return;
                        }
                    }
                    // Ends the stream, so that the graceful shutdown ends.
                    _ = stop.changed() => return,
                }
            }
        });
        Ok(Response::new(ReceiverStream::new(rx)))
    }
}

struct Server {
    stop: watch::Sender<bool>,
    served: JoinHandle<Result<(), tonic::transport::Error>>,
}

impl Server {
    fn start(listener: TcpListener, uptime_s: f64, hung: bool) -> Self {
        let (stop, stopped) = watch::channel(false);
        let service = MonitorServer::new(FakeMonitor {
            uptime_s,
            hung,
            stop: stopped.clone(),
        });
        let mut stopped = stopped;
        let served = tokio::spawn(
            tonic::transport::Server::builder()
                .add_service(service)
                .serve_with_incoming_shutdown(TcpListenerStream::new(listener), async move {
                    let _ = stopped.changed().await;
                }),
        );
        Self { stop, served }
    }

    async fn stop(self) {
        self.stop.send_replace(true);
        let served = tokio::time::timeout(Duration::from_secs(5), self.served).await;
        served
            .expect("the server stops")
            .expect("the server task")
            .expect("the server ran");
    }
}

fn watch(port: u16, token: &str) -> Watch {
    let target = Target {
        token: Some(token.into()),
        ..Target::new(format!("http://127.0.0.1:{port}"))
    };
    let backoff = Backoff {
        initial: Duration::from_millis(50),
        max: Duration::from_millis(400),
    };
    Watch {
        target,
        interval_ms: 20,
        backoff,
    }
}

/// A fake daemon on a free port (snapshots marked uptime 1 s), and a
/// monitor task watching it with `token`.
struct Watched {
    server: Server,
    port: u16,
    actions: mpsc::Receiver<Action>,
    monitor: JoinHandle<()>,
}

impl Watched {
    async fn start(token: &str, hung: bool) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let port = listener.local_addr().unwrap().port();
        let server = Server::start(listener, 1.0, hung);
        let (tx, actions) = mpsc::channel(16);
        let monitor = tokio::spawn(watch(port, token).run(tx));
        Self {
            server,
            port,
            actions,
            monitor,
        }
    }
}

async fn next(actions: &mut mpsc::Receiver<Action>) -> Action {
    let action = tokio::time::timeout(Duration::from_secs(5), actions.recv()).await;
    action
        .expect("an action within 5 s")
        .expect("the monitor task is running")
}

/// Skips snapshots still in flight; the next disconnection's
/// (error, retry_in, attempt).
async fn next_disconnection(actions: &mut mpsc::Receiver<Action>) -> (String, Duration, u32) {
    loop {
        if let Action::Disconnected {
            error,
            retry_in,
            attempt,
        } = next(actions).await
        {
            return (error, retry_in, attempt);
        }
    }
}

/// Skips disconnections; the next snapshot's uptime.
async fn next_snapshot(actions: &mut mpsc::Receiver<Action>) -> f64 {
    loop {
        if let Action::Snapshot(s) = next(actions).await {
            return s.uptime_s;
        }
    }
}

#[tokio::test]
async fn reconnects_with_growing_back_off_when_the_daemon_restarts() {
    let Watched {
        server: first,
        port,
        mut actions,
        monitor,
    } = Watched::start(TOKEN, false).await;

    // Connected at once: snapshots, and no disconnection before them.
    for _ in 0..3 {
        match next(&mut actions).await {
            Action::Snapshot(s) => assert_eq!(s.uptime_s, 1.0),
            other => panic!("expected a snapshot, got {other:?}"),
        }
    }

    // The daemon goes away: each failed try waits twice as long, to the cap.
    first.stop().await;
    let mut delays = vec![];
    for expected_attempt in 1..=5 {
        let (error, retry_in, attempt) = next_disconnection(&mut actions).await;
        assert_eq!(attempt, expected_attempt, "{error}");
        // The stream ends first; then nothing listens on the port.
        if attempt > 1 {
            assert!(
                error.starts_with("cannot connect: ") && error.contains("refused"),
                "{error}"
            );
        }
        delays.push(retry_in.as_millis());
    }
    assert_eq!(delays, [50, 100, 200, 400, 400]);

    // A new daemon on the same port: the task finds it and delivers again.
    let listener = TcpListener::bind(("127.0.0.1", port))
        .await
        .expect("the port is free again");
    let second = Server::start(listener, 2.0, false);
    assert_eq!(next_snapshot(&mut actions).await, 2.0);

    // A snapshot reset the back-off: the next outage starts over.
    second.stop().await;
    let (error, retry_in, attempt) = next_disconnection(&mut actions).await;
    assert_eq!((retry_in, attempt), (Duration::from_millis(50), 1), "{error}");

    // Dropping the console's end stops the task.
    drop(actions);
    tokio::time::timeout(Duration::from_secs(5), monitor)
        .await
        .expect("the task ends")
        .unwrap();
}

#[tokio::test]
async fn a_wrong_token_is_reported_and_gets_no_snapshot() {
    let Watched {
        server,
        mut actions,
        monitor,
        ..
    } = Watched::start("wrong", false).await;
    for expected_attempt in 1..=2 {
        match next(&mut actions).await {
            Action::Disconnected { error, attempt, .. } => {
                assert_eq!(attempt, expected_attempt);
                assert!(
                    error.contains("Unauthenticated") && error.contains("bearer token"),
                    "{error}"
                );
            }
            other => panic!("expected a disconnection, got {other:?}"),
        }
    }
    monitor.abort();
    server.stop().await;
}

#[tokio::test]
async fn a_daemon_that_hangs_counts_as_gone() {
    let Watched {
        server,
        mut actions,
        monitor,
        ..
    } = Watched::start(TOKEN, true).await;
    // Five 20 ms intervals without a snapshot, but 2 s at the least.
    match next(&mut actions).await {
        Action::Disconnected { error, attempt: 1, .. } => assert_eq!(error, "no answer for 2s"),
        other => panic!("expected a disconnection, got {other:?}"),
    }
    monitor.abort();
    server.stop().await;
}
