//! `carictl replay SESSION.jsonl [--addr URL --ca PEM --token T] [--fast]
//! [--preview WxH] [--out DIR] [--synthesize] [--mesh]`: streams a recorded
//! session to caricd over `Caric.Draw`, prints each answer with its round
//! trip, then a summary; writes the final curves (and the last preview, the
//! synthesized caricature and its mesh) to DIR.
//!
//! Real time (the default) sends each edit at its recorded time after the
//! first, its samples batched as a tablet reports them, without waiting for
//! answers; `--fast` sends everything at once. Each answer's round trip runs
//! from the last event it answers going out to the answer coming in.
//!
//! Exit codes: 0 when every event applied, 3 when some were refused, 1 when
//! the Open was refused or the stream or a call failed.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use caric_wire::connect::Target;
use caric_wire::v1::{Face, Open, PreviewKind, ViewCurves, open};
use carictl::drive::{DrawSession, Ledger, Pace, Reply, Verdict};
use carictl::plan;
use carictl::{ClientError, PreviewSize, quantile, synthesize};
use serde::Serialize;

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The recorded session (caricshop session format, version 1 or 2); its
    /// photo is read from the path it names, relative to the script.
    #[arg(value_name = "SESSION.jsonl")]
    script: PathBuf,
    #[command(flatten)]
    target: Target,
    /// Send everything as fast as possible, without waiting for answers
    /// (which may then come back superseded); otherwise in real time, as
    /// recorded.
    #[arg(long)]
    fast: bool,
    /// Ask for a preview frame of this size with every answer.
    #[arg(long, value_name = "WxH")]
    preview: Option<PreviewSize>,
    /// Pen samples are sent in batches spanning under this many ms (a
    /// tablet's report interval); 0 sends each alone.
    #[arg(long, value_name = "MS", default_value_t = 8.0)]
    batch_ms: f64,
    /// Write curves.json (the final curves of both views), preview.jpg
    /// (the last preview, with --preview), caricature.png (--synthesize)
    /// and caricature.obj (--mesh) into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Then synthesize the caricature photo at full resolution (Caric.Synthesize).
    #[arg(long, requires = "out")]
    synthesize: bool,
    /// With --synthesize, also fetch the caricature mesh M_c.
    #[arg(long, requires = "synthesize")]
    mesh: bool,
    /// Give up when an answer takes longer than this, in seconds.
    #[arg(long, value_name = "S", default_value_t = 120)]
    timeout: u64,
}

#[derive(Debug, thiserror::Error)]
enum Error {
    #[error("{}: {source}", path.display())]
    Script {
        path: PathBuf,
        source: caric_session::ScriptError,
    },
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error("cannot write {}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error("the last edit was answered superseded and no answer carried the curves after it")]
    StaleCurves,
    #[error("cannot start the async runtime: {0}")]
    Runtime(std::io::Error),
}

pub fn run(args: &ReplayArgs) -> ExitCode {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(Error::Runtime);
    let replayed = runtime.and_then(|rt| rt.block_on(replay(args)));
    match replayed {
        Ok(0) => ExitCode::SUCCESS,
        Ok(refused) => {
            eprintln!("carictl: {refused} event(s) refused");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("carictl: {e}");
            ExitCode::from(1)
        }
    }
}

/// Replays the script; the number of refused events.
async fn replay(args: &ReplayArgs) -> Result<usize, Error> {
    let bad_script = |source| Error::Script {
        path: args.script.clone(),
        source,
    };
    let script = caric_session::read(&args.script).map_err(bad_script)?;
    let photo = script.photo.load().map_err(bad_script)?;
    let connection = args.target.connect().await.map_err(ClientError::from)?;
    let open = Open {
        photo: Some(open::Photo::PhotoBytes(photo)),
        face_index: script.face as u32,
        preview_size: args.preview.map(|p| p.0),
        face_box: script.face_box.map(|[x0, y0, x1, y1]| Face {
            x: x0,
            y: y0,
            width: x1 - x0,
            height: y1 - y0,
            score: 0.0,
        }),
        preview_kind: PreviewKind::Jpeg.into(),
        mesh: false,
        preview_region: None,
    };
    let timeout = Duration::from_secs(args.timeout);
    let mut session = DrawSession::open(connection.clone(), open, timeout).await?;
    let o = &session.opened;
    println!(
        "{:>6} {:<12} {:>9.1} ms  opened {} ({} face(s), face {})",
        0,
        plan::Kind::Open.name(),
        session.open_time.as_secs_f64() * 1e3,
        o.session_id,
        o.faces.len(),
        o.face_index
    );
    let pace = if args.fast { Pace::Fast } else { Pace::Recorded };
    session
        .run(plan::edits(&script, args.batch_ms), pace, |reply| {
            println!("{}", reply_line(reply))
        })
        .await?;
    println!("{}", summary(&session.ledger));
    if let Some(dir) = &args.out {
        write_outputs(dir, &session.ledger, args.preview.is_some())?;
        if args.synthesize {
            let done = synthesize::synthesize(connection, &session.opened, args.mesh, |stage| {
                println!("synthesis {:<13} {:>9.1} ms", stage.stage, stage.ms);
            })
            .await?;
            println!(
                "synthesis {:<13} {:>9.1} ms ({}×{})",
                "total", done.total_ms, done.picture_size.width, done.picture_size.height
            );
            write(&dir.join("caricature.png"), &done.picture)?;
            if let Some(mesh) = &done.mesh {
                write(&dir.join("caricature.obj"), mesh)?;
            }
        }
    }
    // The synthesis needs the session, which closing the stream ends.
    Ok(session.close().await?.refused())
}

/// One answer as printed: index, kind, round trip, verdict.
fn reply_line(r: &Reply) -> String {
    let head = format!(
        "{:>6} {:<12} {:>9.1} ms",
        r.index,
        r.kind.name(),
        r.round_trip.as_secs_f64() * 1e3
    );
    let dropped = |d: bool| if d { ", preview dropped" } else { "" };
    match &r.verdict {
        Verdict::Applied {
            preview_bytes,
            preview_dropped,
            timings,
        } => {
            let stages: Vec<String> = timings.iter().map(|t| format!("{} {:.1}", t.stage, t.ms)).collect();
            let preview = if *preview_bytes > 0 {
                format!(", preview {:.1} kB", *preview_bytes as f64 / 1e3)
            } else {
                String::new()
            };
            format!(
                "{head}  applied{preview}{}  [{}]",
                dropped(*preview_dropped),
                stages.join(", ")
            )
        }
        Verdict::Superseded { preview_dropped } => format!("{head}  applied, superseded{}", dropped(*preview_dropped)),
        Verdict::Refused { code, message } => format!("{head}  refused {}: {message}", code.as_str_name()),
    }
}

fn summary(l: &Ledger) -> String {
    let rt = l.round_trips_ms(None);
    format!(
        "sent {} event(s); answered {}: {} refused, {} superseded, {} preview(s) dropped; round trip median {:.1} ms, max {:.1} ms",
        l.events_sent(),
        l.replies.len(),
        l.refused(),
        l.superseded(),
        l.previews_dropped(),
        quantile(&rt, 0.5),
        rt.last().copied().unwrap_or(f64::NAN)
    )
}

/// `curves.json`: each view's curves in the daemon's order.
#[derive(Serialize)]
struct CurvesJson {
    front: Vec<CurveJson>,
    side: Vec<CurveJson>,
}

#[derive(Serialize)]
struct CurveJson {
    name: String,
    closed: bool,
    points: Vec<[f32; 2]>,
}

fn curves_json(v: &ViewCurves) -> Vec<CurveJson> {
    v.curves
        .iter()
        .map(|c| CurveJson {
            name: c.name.clone(),
            closed: c.closed,
            points: c.xy.chunks_exact(2).map(|p| [p[0], p[1]]).collect(),
        })
        .collect()
}

fn write_outputs(dir: &Path, l: &Ledger, preview: bool) -> Result<(), Error> {
    if l.curves_stale {
        return Err(Error::StaleCurves);
    }
    std::fs::create_dir_all(dir).map_err(|source| Error::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let json = CurvesJson {
        front: curves_json(&l.curves.0),
        side: curves_json(&l.curves.1),
    };
    let text = serde_json::to_string_pretty(&json).expect("curves serialize") + "\n";
    write(&dir.join("curves.json"), text.as_bytes())?;
    if let (true, Some(jpeg)) = (preview, &l.preview) {
        write(&dir.join("preview.jpg"), jpeg)?;
    }
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    std::fs::write(path, bytes).map_err(|source| Error::Write {
        path: path.to_path_buf(),
        source,
    })
}
