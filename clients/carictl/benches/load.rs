//! Load benchmark: `cargo bench -p carictl --bench load -- [--sessions 16]
//! [--seconds 60] [--rate 120] [--batch-ms 0] [--preview 455x568] [--previews jpeg|warp-field]
//! [--stagger-ms 1000] [--addr URL]`.
//!
//! Each session is a tablet on loopback with an artist at it: it opens the
//! test photo with previews on, then draws the strokes of
//! `tests/scripts/obama_enlarge_nose.jsonl` at `rate` samples a second (the
//! points as recorded, retimed), each stroke sent only after the answer to
//! the one before, then undoes them all, and again until the time is up
//! (the tablets starting at moments spread over `stagger-ms`);
//! every edit must apply. Without `--addr` it spawns the release `caricd`
//! (`cargo build --release -p caricd` first) on a free port with a
//! temporary journal, and reads its memory and CPU time from /proc.
//! Prints per-stroke round trips (StrokeEnd sent → its Updated, curves and
//! preview, back) as p50/p90/p99/max, edits sent against answered, drops,
//! refusals, and the daemon's resources.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use caric_session::{self, Event as Recorded, RecordedStroke};
use caric_wire::connect::Target;
use caric_wire::v1::{Open, PreviewKind, open};
use carictl::drive::{DrawSession, Ledger, Pace, Verdict};
use carictl::plan::{self, Edit, Kind};
use carictl::{ClientError, PreviewSize, quantile};
use clap::Parser;
use tokio::sync::Barrier;

#[derive(Parser)]
struct Args {
    /// Concurrent drawing sessions.
    #[arg(long, default_value_t = 16)]
    sessions: usize,
    /// How long they draw, in seconds.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Pen samples a second.
    #[arg(long, default_value_t = 120.0)]
    rate: f64,
    /// Samples batched into one StrokeMove over this many ms (0: one each).
    #[arg(long, default_value_t = 0.0)]
    batch_ms: f64,
    /// The preview frame each session asks for.
    #[arg(long, default_value = "455x568")]
    preview: PreviewSize,
    /// How previews come: JPEG frames (carictl's way), or the warp field and
    /// M_c's vertices a client that draws the preview and the 3D face
    /// itself asks for (the tablet page's).
    #[arg(long, value_enum, default_value_t = Previews::Jpeg)]
    previews: Previews,
    /// Tablets start drawing at evenly spread moments over this many ms
    /// once all have opened (artists are not in step); 0: all at once, in
    /// step, the worst case.
    #[arg(long, default_value_t = 1000.0)]
    stagger_ms: f64,
    /// A daemon already serving; without it, one is spawned.
    #[arg(long)]
    addr: Option<String>,
    /// How long to wait for any answer, in seconds.
    #[arg(long, default_value_t = 120)]
    timeout: u64,
    /// Passed by `cargo bench`.
    #[arg(long, hide = true)]
    bench: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Previews {
    Jpeg,
    WarpField,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match bench(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(3),
        Err(e) => {
            eprintln!("load: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs the load; whether every edit applied and every session ended cleanly.
fn bench(args: &Args) -> Result<bool, String> {
    let script_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/scripts/obama_enlarge_nose.jsonl");
    let script = caric_session::read(&script_path).map_err(|e| format!("{}: {e}", script_path.display()))?;
    let photo = script.photo.load().map_err(|e| e.to_string())?;
    let strokes: Vec<RecordedStroke> = script
        .events
        .iter()
        .filter_map(|e| match e {
            Recorded::Stroke(s) => Some(plan::retimed(s, args.rate)),
            _ => None,
        })
        .collect();
    let daemon = match &args.addr {
        Some(addr) => Daemon::Given(addr.clone()),
        None => Daemon::spawn()?,
    };
    // Settled after loading the models.
    std::thread::sleep(Duration::from_millis(500));
    let idle = daemon.pid().map(|pid| proc_status(pid, "VmRSS"));
    let cpu_before = daemon.pid().and_then(cpu_seconds);
    let own_before = cpu_seconds(std::process::id());
    let sampler = daemon.pid().map(RssSampler::start);

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    let started = Instant::now();
    let outcomes = rt.block_on(run_sessions(args, daemon.addr(), photo, strokes));
    let wall = started.elapsed();

    let peak_sampled = sampler.map(RssSampler::stop);
    std::thread::sleep(Duration::from_millis(500));
    let end = daemon.pid().map(|pid| proc_status(pid, "VmRSS"));
    let hwm = daemon.pid().map(|pid| proc_status(pid, "VmHWM"));
    let cpu = daemon
        .pid()
        .and_then(cpu_seconds)
        .zip(cpu_before)
        .map(|(now, before)| now - before);
    let own = cpu_seconds(std::process::id())
        .zip(own_before)
        .map(|(now, before)| now - before);
    drop(daemon);

    let report = Report::new(&outcomes);
    println!(
        "caricd load: {} session(s) × {:.0} s, {:.0} samples/s ({}), preview {}×{} as {:?}, {}",
        args.sessions,
        args.seconds,
        args.rate,
        if args.batch_ms > 0.0 {
            format!("{} ms batches", args.batch_ms)
        } else {
            "one StrokeMove a sample".into()
        },
        args.preview.0.width,
        args.preview.0.height,
        args.previews,
        match &args.addr {
            Some(addr) => format!("daemon at {addr}"),
            None => "daemon spawned".into(),
        }
    );
    report.print();
    let mib = |kib: Option<Option<u64>>| {
        kib.flatten()
            .map_or("n/a".into(), |k| format!("{:.0} MiB", k as f64 / 1024.0))
    };
    println!(
        "{:<32} {} / {} (VmHWM {}) / {}",
        "daemon RSS idle / peak / end",
        mib(idle),
        mib(peak_sampled.map(Some)),
        mib(hwm),
        mib(end)
    );
    // The clients share the machine with the daemon: their CPU too.
    for (name, seconds) in [("daemon CPU (user + system)", cpu), ("clients' CPU (this bench)", own)] {
        match seconds {
            Some(s) => println!(
                "{name:<32} {s:.1} s over {:.1} s ({:.2} cores)",
                wall.as_secs_f64(),
                s / wall.as_secs_f64()
            ),
            None => println!("{name:<32} n/a"),
        }
    }
    if let Some(s) = cpu.filter(|_| report.edits_answered > 0) {
        println!(
            "{:<32} {:.1} ms",
            "daemon CPU an edit",
            1e3 * s / report.edits_answered as f64
        );
    }
    Ok(report.clean())
}

/// What one session did.
struct Outcome {
    /// Its ledger, if it opened.
    ledger: Option<Ledger>,
    /// The Open's round trip.
    open_ms: Option<f64>,
    error: Option<ClientError>,
}

async fn run_sessions(args: &Args, addr: String, photo: Vec<u8>, strokes: Vec<RecordedStroke>) -> Vec<Outcome> {
    // Everyone opens, then everyone draws for the same minute.
    let barrier = Arc::new(Barrier::new(args.sessions));
    let undos = strokes.iter().map(|_| Recorded::Undo { t: 0.0 });
    let cycle = strokes.iter().cloned().map(Recorded::Stroke).chain(undos);
    let cycle: Arc<Vec<Edit>> = Arc::new(cycle.filter_map(|e| plan::edit(&e, args.batch_ms)).collect());
    let tasks: Vec<_> = (0..args.sessions)
        .map(|k| {
            let start = Duration::from_secs_f64(args.stagger_ms * 1e-3 * k as f64 / args.sessions as f64);
            let open = Open {
                photo: Some(open::Photo::PhotoBytes(photo.clone())),
                face_index: 0,
                preview_size: Some(args.preview.0),
                face_box: None,
                preview_kind: match args.previews {
                    Previews::Jpeg => PreviewKind::Jpeg,
                    Previews::WarpField => PreviewKind::WarpField,
                }
                .into(),
                // The page asks for M_c with every answer too.
                mesh: matches!(args.previews, Previews::WarpField),
                preview_region: None,
            };
            let (target, barrier, cycle) = (Target::new(addr.clone()), barrier.clone(), cycle.clone());
            let (seconds, timeout) = (args.seconds, Duration::from_secs(args.timeout));
            tokio::spawn(async move { tablet(target, open, barrier, start, cycle, seconds, timeout).await })
        })
        .collect();
    let mut outcomes = Vec::new();
    for task in tasks {
        let failed = |e| Outcome {
            ledger: None,
            open_ms: None,
            error: Some(ClientError::Unexpected(format!("the session task failed: {e}"))),
        };
        outcomes.push(task.await.unwrap_or_else(failed));
    }
    outcomes
}

/// One tablet: open, wait for the others, wait `start`, draw the cycle
/// until `seconds` are up.
async fn tablet(
    target: Target,
    open: Open,
    barrier: Arc<Barrier>,
    start: Duration,
    cycle: Arc<Vec<Edit>>,
    seconds: f64,
    timeout: Duration,
) -> Outcome {
    let opened = match target.connect().await {
        Ok(connection) => DrawSession::open(connection, open, timeout).await,
        Err(e) => Err(e.into()),
    };
    barrier.wait().await;
    tokio::time::sleep(start).await;
    let mut session = match opened {
        Ok(s) => s,
        Err(e) => {
            return Outcome {
                ledger: None,
                open_ms: None,
                error: Some(e),
            };
        }
    };
    let open_ms = Some(session.open_time.as_secs_f64() * 1e3);
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    let edits = (0..)
        .map(|i| cycle[i % cycle.len()].clone())
        .take_while(|_| Instant::now() < deadline);
    if let Err(e) = session.run(edits, Pace::AfterAnswer, |_| {}).await {
        return Outcome {
            ledger: Some(session.ledger),
            open_ms,
            error: Some(e),
        };
    }
    match session.close().await {
        Ok(ledger) => Outcome {
            ledger: Some(ledger),
            open_ms,
            error: None,
        },
        Err(e) => Outcome {
            ledger: None,
            open_ms,
            error: Some(e),
        },
    }
}

/// The sessions' ledgers summed up.
struct Report {
    strokes: Vec<f64>,
    undos: Vec<f64>,
    opens: Vec<f64>,
    strokes_sent: usize,
    strokes_answered: usize,
    edits_sent: usize,
    edits_answered: usize,
    superseded: usize,
    previews_dropped: usize,
    /// Applied strokes that came without a preview frame.
    previews_missing: usize,
    refusals: Vec<String>,
    errors: Vec<String>,
}

impl Report {
    fn new(outcomes: &[Outcome]) -> Self {
        let mut r = Report {
            strokes: Vec::new(),
            undos: Vec::new(),
            opens: outcomes.iter().filter_map(|o| o.open_ms).collect(),
            strokes_sent: 0,
            strokes_answered: 0,
            edits_sent: 0,
            edits_answered: 0,
            superseded: 0,
            previews_dropped: 0,
            previews_missing: 0,
            refusals: Vec::new(),
            errors: outcomes
                .iter()
                .filter_map(|o| o.error.as_ref().map(|e| e.to_string()))
                .collect(),
        };
        for l in outcomes.iter().filter_map(|o| o.ledger.as_ref()) {
            let answering = [Kind::StrokeEnd, Kind::Undo];
            r.strokes_sent += l.sent_of(Kind::StrokeEnd);
            r.edits_sent += answering.iter().map(|&k| l.sent_of(k)).sum::<usize>();
            r.superseded += l.superseded();
            r.previews_dropped += l.previews_dropped();
            for reply in &l.replies {
                r.edits_answered += usize::from(answering.contains(&reply.kind));
                r.strokes_answered += usize::from(reply.kind == Kind::StrokeEnd);
                let ms = reply.round_trip.as_secs_f64() * 1e3;
                match (&reply.verdict, reply.kind) {
                    (Verdict::Applied { preview_bytes, .. }, Kind::StrokeEnd) => {
                        r.strokes.push(ms);
                        r.previews_missing += usize::from(*preview_bytes == 0);
                    }
                    (Verdict::Applied { .. }, _) => r.undos.push(ms),
                    (Verdict::Refused { code, message }, kind) => r.refusals.push(format!(
                        "event {} ({}): {}: {message}",
                        reply.index,
                        kind.name(),
                        code.as_str_name()
                    )),
                    (Verdict::Superseded { .. }, _) => {}
                }
            }
        }
        for v in [&mut r.strokes, &mut r.undos, &mut r.opens] {
            v.sort_by(f64::total_cmp);
        }
        r
    }

    fn clean(&self) -> bool {
        self.refusals.is_empty() && self.errors.is_empty() && self.strokes_sent == self.strokes_answered
    }

    fn print(&self) {
        println!(
            "{:<32} {:>8} {:>8} {:>8} {:>8} {:>7}",
            "round trip (ms)", "p50", "p90", "p99", "max", "n"
        );
        for (name, v) in [
            ("stroke (StrokeEnd → Updated)", &self.strokes),
            ("undo", &self.undos),
            ("open (shapeRec)", &self.opens),
        ] {
            let q = |q| quantile(v, q);
            println!(
                "{name:<32} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>7}",
                q(0.5),
                q(0.9),
                q(0.99),
                q(1.0),
                v.len()
            );
        }
        println!(
            "{:<32} {} / {} (lost {})",
            "strokes sent / answered",
            self.strokes_sent,
            self.strokes_answered,
            self.strokes_sent - self.strokes_answered.min(self.strokes_sent)
        );
        println!(
            "{:<32} {} / {}",
            "edits sent / answered", self.edits_sent, self.edits_answered
        );
        println!("{:<32} {}", "superseded", self.superseded);
        println!(
            "{:<32} {} dropped, {} missing",
            "preview frames", self.previews_dropped, self.previews_missing
        );
        println!("{:<32} {}", "refused", self.refusals.len());
        println!("{:<32} {}", "failed sessions", self.errors.len());
        for line in self.refusals.iter().chain(&self.errors).take(8) {
            println!("  {line}");
        }
    }
}

/// The daemon under load: given, or spawned here (and killed when dropped).
enum Daemon {
    Given(String),
    Spawned {
        child: Child,
        addr: String,
        journal: PathBuf,
    },
}

impl Daemon {
    /// Spawns the release caricd beside this bench on a free port, and
    /// waits until it serves.
    fn spawn() -> Result<Self, String> {
        // The bench runs from target/release/deps; caricd is in target/release.
        let exe = std::env::current_exe().map_err(|e| e.to_string())?;
        let bin = exe
            .parent()
            .and_then(Path::parent)
            .map(|d| d.join("caricd"))
            .filter(|b| b.is_file());
        let bin =
            bin.ok_or("no release caricd beside this bench: build it first with `cargo build --release -p caricd`")?;
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| e.to_string())?
            .port();
        let journal = std::env::temp_dir().join(format!("caricd-load-{}", std::process::id()));
        let mut child = Command::new(&bin)
            .arg("--listen")
            .arg(format!("127.0.0.1:{port}"))
            .arg("--journal")
            .arg(&journal)
            .env("RUST_LOG", "info")
            .env_remove("CARICD_TOKEN")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
        let stderr = child.stderr.take().ok_or("no stderr from caricd")?;
        let (tx, rx) = std::sync::mpsc::channel();
        // Reads the log until it says it serves, then keeps draining it so
        // the daemon never blocks on a full pipe.
        std::thread::spawn(move || {
            let mut last = Vec::new();
            let mut ready = Some(tx);
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if line.contains("serving caricshop.v1") {
                    if let Some(tx) = ready.take() {
                        let _ = tx.send(Ok(()));
                    }
                } else if ready.is_some() {
                    last.push(line);
                }
            }
            if let Some(tx) = ready {
                let _ = tx.send(Err(last.join("\n")));
            }
        });
        let daemon = Daemon::Spawned {
            child,
            addr: format!("http://127.0.0.1:{port}"),
            journal,
        };
        match rx.recv_timeout(Duration::from_secs(300)) {
            Ok(Ok(())) => Ok(daemon),
            Ok(Err(log)) => Err(format!("caricd exited before serving:\n{log}")),
            Err(_) => Err("caricd did not serve within 300 s".into()),
        }
    }

    fn addr(&self) -> String {
        match self {
            Daemon::Given(addr) | Daemon::Spawned { addr, .. } => addr.clone(),
        }
    }

    fn pid(&self) -> Option<u32> {
        match self {
            Daemon::Given(_) => None,
            Daemon::Spawned { child, .. } => Some(child.id()),
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Daemon::Spawned { child, journal, .. } = self {
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_dir_all(journal);
        }
    }
}

/// A `kB` field of /proc/PID/status (VmRSS, VmHWM), in KiB.
fn proc_status(pid: u32, field: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status
        .lines()
        .find(|l| l.starts_with(field) && l[field.len()..].starts_with(':'))?;
    line[field.len() + 1..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// User plus system CPU seconds of `pid` (/proc/PID/stat, fields 14 and 15).
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name may hold spaces: fields count from after its ')'.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / clock_ticks())
}

/// The kernel's clock ticks a second (`getconf CLK_TCK`; 100 on Linux).
fn clock_ticks() -> f64 {
    let out = Command::new("getconf").arg("CLK_TCK").output().ok();
    out.and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(100.0)
}

/// Samples a process's VmRSS every 200 ms; keeps the largest.
struct RssSampler {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<u64>,
}

impl RssSampler {
    fn start(pid: u32) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut peak = 0;
            while !flag.load(Ordering::Relaxed) {
                peak = peak.max(proc_status(pid, "VmRSS").unwrap_or(0));
                std::thread::sleep(Duration::from_millis(200));
            }
            peak
        });
        Self { stop, thread }
    }

    /// The largest VmRSS seen, KiB.
    fn stop(self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap_or(0)
    }
}
