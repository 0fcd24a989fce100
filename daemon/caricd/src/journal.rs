//! The sessions' journal: so that a crash or a restart loses no accepted
//! edit. One directory a session, named by its id:
//!
//! - `photo`: the photo as the journal keeps it (its metadata stripped);
//! - `client.json`: the daemon's own: the session's token and preview size;
//! - `session.jsonl`: the session as a session script (version 2 of
//!   `caric-session`'s FORMAT.md, whose "Journals" section says what is
//!   written when): the photo and face, then every accepted edit and where
//!   the pipeline exaggerated (several edits may share one exaggeration),
//!   synced to disk before the edits are answered.
//!
//! A session restored from it replays the same edits with the same
//! exaggerations, so its M_c is the one its client last saw; so does
//! `carictl edit DIR/photo --script DIR/session.jsonl`.

use std::collections::HashSet;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use caric_session::{Event, Record, ScriptError, ScriptReader, ScriptWriter, Sequence, SessionScript, sha256_hex};
use serde::{Deserialize, Serialize};

use crate::key::Key;
use crate::preview::{PreviewKind, PreviewRequest};

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("journal {path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("journal {path}: {source}")]
    Script { path: PathBuf, source: ScriptError },
    #[error("journal {path}: written by an older caricd (an unversioned edits.jsonl); set aside")]
    Older { path: PathBuf },
}

/// The daemon's own part of a session's journal: what the session script
/// does not hold.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClientMeta {
    pub token: String,
    /// The preview's size, if the client asked for previews.
    preview: Option<(u32, u32)>,
    /// Absent in journals from before warp-field previews: JPEG.
    #[serde(default, skip_serializing_if = "PreviewKind::is_jpeg")]
    preview_kind: PreviewKind,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    preview_mesh: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    preview_region: Option<[f32; 4]>,
}

impl ClientMeta {
    pub fn new(token: String, preview: Option<PreviewRequest>) -> Self {
        Self {
            token,
            preview: preview.map(|p| (p.width, p.height)),
            preview_kind: preview.map(|p| p.kind).unwrap_or_default(),
            preview_mesh: preview.is_some_and(|p| p.mesh),
            preview_region: preview.and_then(|p| p.region),
        }
    }

    /// The previews the session's last client asked for.
    pub fn preview(&self) -> Option<PreviewRequest> {
        self.preview.map(|(width, height)| PreviewRequest {
            width,
            height,
            kind: self.preview_kind,
            mesh: self.preview_mesh,
            region: self.preview_region,
        })
    }
}

/// The face a session edits, as its script records it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JournalFace {
    pub index: usize,
    /// The face's detector box, which finds it again where a newer shapeRec
    /// numbers the faces differently.
    pub bbox: [f32; 4],
}

const PHOTO: &str = "photo";
const CLIENT: &str = "client.json";
const SCRIPT: &str = "session.jsonl";

/// The journal's directory.
#[derive(Debug, Clone)]
pub struct Journal {
    root: PathBuf,
}

/// A session's journal, open for appending.
#[derive(Debug)]
pub struct SessionJournal {
    dir: PathBuf,
    script: Box<dyn ScriptFile>,
    /// The script's order state after what is on disk: the next records
    /// are checked against it.
    sequence: Sequence,
    /// The session's clock: `clock_ms` at `since`.
    since: Instant,
    clock_ms: f64,
    /// Accepted edits written so far, and the script's bytes.
    count: u64,
    bytes: u64,
    /// A failed append could not be cut off.
    broken: bool,
}

/// A session read back from the journal.
pub struct JournalledSession {
    pub id: Key,
    pub meta: ClientMeta,
    pub photo: Vec<u8>,
    pub script: SessionScript,
    pub journal: SessionJournal,
}

impl Journal {
    /// The journal at `root`, made (private to this user) if missing.
    pub fn open(root: &Path) -> Result<Self, JournalError> {
        create_private_dir(root)?;
        Ok(Self {
            root: root.to_path_buf(),
        })
    }

    /// Starts session `id`'s journal with its photo, the face it edits and
    /// `meta`.
    pub fn create(
        &self,
        id: Key,
        meta: &ClientMeta,
        photo: &[u8],
        face: JournalFace,
    ) -> Result<SessionJournal, JournalError> {
        let dir = self.root.join(id.to_string());
        create_private_dir(&dir)?;
        sync_dir(&self.root)?;
        write_synced(&dir.join(PHOTO), photo)?;
        let json = serde_json::to_vec(meta).expect("ClientMeta serializes");
        write_synced(&dir.join(CLIENT), &json)?;
        let path = dir.join(SCRIPT);
        let script_error = |source| JournalError::Script {
            path: path.clone(),
            source,
        };
        let mut writer = ScriptWriter::new(Vec::new()).map_err(script_error)?;
        for record in [
            Record::Photo {
                path: PHOTO.into(),
                sha256: sha256_hex(photo),
            },
            Record::Face(face.index),
            Record::FaceBox(face.bbox),
        ] {
            writer.write(&record).map_err(script_error)?;
        }
        let sequence = writer.sequence().clone();
        let preamble = writer.finish().map_err(script_error)?;
        write_synced(&path, &preamble)?;
        let script = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|source| JournalError::Io {
                path: path.clone(),
                source,
            })?;
        sync_dir(&dir)?;
        let bytes = preamble.len() as u64;
        Ok(SessionJournal {
            dir,
            script: Box::new(script),
            sequence,
            since: Instant::now(),
            clock_ms: 0.0,
            count: 0,
            bytes,
            broken: false,
        })
    }

    /// Every session in the journal; those that cannot be read are
    /// reported and left where they are.
    pub fn restore_all(&self) -> Result<(Vec<JournalledSession>, Vec<JournalError>), JournalError> {
        let io = |source| JournalError::Io {
            path: self.root.clone(),
            source,
        };
        let mut restored = Vec::new();
        let mut failed = Vec::new();
        for dir in fs::read_dir(&self.root).map_err(io)? {
            let dir = dir.map_err(io)?.path();
            let Some(id) = dir.file_name().and_then(|n| n.to_str()).and_then(Key::parse) else {
                continue;
            };
            match read_session(id, &dir) {
                Ok(r) => restored.push(r),
                Err(e) => failed.push(e),
            }
        }
        Ok((restored, failed))
    }

    /// Deletes the session directories not in `serving` whose files were
    /// last written more than `retention` ago (sessions set aside: their
    /// journal did not read or replay, or their work panicked); the ids
    /// deleted, and what could not be.
    pub fn remove_set_aside(&self, serving: &HashSet<Key>, retention: Duration) -> (Vec<Key>, Vec<JournalError>) {
        let io = |path: &Path, source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let (mut removed, mut failed) = (Vec::new(), Vec::new());
        let dirs = match fs::read_dir(&self.root) {
            Ok(dirs) => dirs,
            Err(e) => return (removed, vec![io(&self.root, e)]),
        };
        for dir in dirs.flatten().map(|d| d.path()) {
            let Some(id) = dir.file_name().and_then(|n| n.to_str()).and_then(Key::parse) else {
                continue;
            };
            if serving.contains(&id) {
                continue;
            }
            match last_written(&dir) {
                Ok(t) if t.elapsed().is_ok_and(|age| age > retention) => match fs::remove_dir_all(&dir) {
                    Ok(()) => removed.push(id),
                    Err(e) => failed.push(io(&dir, e)),
                },
                Ok(_) => {}
                Err(e) => failed.push(io(&dir, e)),
            }
        }
        (removed, failed)
    }

    /// [`Journal::remove_set_aside`], each removal and failure logged.
    pub fn remove_set_aside_and_log(&self, serving: &HashSet<Key>, retention: Duration) {
        let (removed, failed) = self.remove_set_aside(serving, retention);
        for id in removed {
            tracing::info!(session = ?id, "a session set aside for longer than the retention was deleted");
        }
        for e in failed {
            tracing::warn!("a session set aside could not be deleted: {e}");
        }
    }
}

/// The newest modification time of `dir` and the files in it.
fn last_written(dir: &Path) -> io::Result<SystemTime> {
    let mut newest = fs::metadata(dir)?.modified()?;
    for entry in fs::read_dir(dir)? {
        newest = newest.max(entry?.metadata()?.modified()?);
    }
    Ok(newest)
}

impl SessionJournal {
    /// Appends `events` (accepted edits, and an [`Event::Exaggerate`] where
    /// the pipeline exaggerated) and syncs them to disk, all or none: a
    /// failed append is cut off again, so the file holds only what was
    /// answered as accepted. If even that fails, the journal refuses every
    /// later append (its end is no longer known). The events' times are
    /// replaced by the session's clock (FORMAT.md, "Journals").
    pub fn append(&mut self, events: &[Event]) -> Result<(), JournalError> {
        if events.is_empty() {
            return Ok(());
        }
        let path = self.dir.join(SCRIPT);
        if self.broken {
            let message = "an earlier append failed and could not be taken back".to_string();
            return Err(JournalError::Io {
                path,
                source: io::Error::other(message),
            });
        }
        let now = self.clock_ms + self.since.elapsed().as_secs_f64() * 1e3;
        let mut writer = ScriptWriter::resume(Vec::new(), self.sequence.clone());
        for event in events {
            for record in on_clock(event, now, writer.sequence().clock()) {
                writer.write(&record).map_err(|source| JournalError::Script {
                    path: path.clone(),
                    source,
                })?;
            }
        }
        let sequence = writer.sequence().clone();
        let text = writer.finish().map_err(|source| JournalError::Script {
            path: path.clone(),
            source,
        })?;
        if let Err(source) = self.script.append(&text) {
            self.broken = self.script.truncate(self.bytes).is_err();
            return Err(JournalError::Io { path, source });
        }
        self.sequence = sequence;
        self.count += events.iter().filter(|e| !matches!(e, Event::Exaggerate { .. })).count() as u64;
        self.bytes += text.len() as u64;
        Ok(())
    }

    /// About the bytes `event` takes in the journal (its times written as
    /// they are, not as the clock will make them).
    pub fn size_of(event: &Event) -> u64 {
        event.to_records().iter().map(|r| r.to_line().len() as u64 + 1).sum()
    }

    /// Accepted edits in the journal.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Bytes of the journal's edits.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Deletes the session's journal (it ended).
    pub fn remove(self) -> Result<(), JournalError> {
        fs::remove_dir_all(&self.dir).map_err(|source| JournalError::Io {
            path: self.dir.clone(),
            source,
        })
    }
}

/// `event`'s records, with the times of the session's clock: `now` (ms),
/// but never before `clock`, the script's time so far. A stroke keeps its
/// samples' intervals and is placed to end at `now`.
fn on_clock(event: &Event, now: f64, clock: f64) -> Vec<Record> {
    let at = now.max(clock);
    let retimed = match event {
        Event::Stroke(s) => {
            let (first, last) = (
                s.samples.first().map_or(0.0, |p| p.t_ms),
                s.samples.last().map_or(0.0, |p| p.t_ms),
            );
            let shift = (at - last).max(clock - first);
            let mut s = s.clone();
            // Adding one shift keeps the samples' order; the max keeps the
            // first from rounding below the clock.
            for p in &mut s.samples {
                p.t_ms = (p.t_ms + shift).max(clock);
            }
            s.t_begin = s.samples.first().map_or(at, |p| p.t_ms);
            s.t_end = s.samples.last().map_or(at, |p| p.t_ms);
            Event::Stroke(s)
        }
        Event::View { view, .. } => Event::View { t: at, view: *view },
        Event::Undo { .. } => Event::Undo { t: at },
        Event::Auto { strength, .. } => Event::Auto {
            t: at,
            strength: *strength,
        },
        Event::Expression { weights, .. } => Event::Expression {
            t: at,
            weights: weights.clone(),
        },
        Event::Redo { .. } => Event::Redo { t: at },
        Event::Mouth { template, .. } => Event::Mouth {
            t: at,
            template: template.clone(),
        },
        Event::Ear { outlines, .. } => Event::Ear {
            t: at,
            outlines: outlines.clone(),
        },
        Event::Exaggerate { .. } => Event::Exaggerate { t: at },
    };
    retimed.to_records()
}

/// Where a session's script is appended: the file, or in tests one that
/// fails as a full disk does.
trait ScriptFile: Send + std::fmt::Debug {
    /// Writes `bytes` at the end and syncs them.
    fn append(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Cuts the file to `len` bytes and syncs it.
    fn truncate(&mut self, len: u64) -> io::Result<()>;
}

/// Opened for appending: once cut, the next write goes to the new end.
impl ScriptFile for File {
    fn append(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.write_all(bytes)?;
        self.sync_data()
    }

    fn truncate(&mut self, len: u64) -> io::Result<()> {
        self.set_len(len)?;
        self.sync_data()
    }
}

fn read_session(id: Key, dir: &Path) -> Result<JournalledSession, JournalError> {
    let read = |name: &str| {
        let path = dir.join(name);
        fs::read(&path).map_err(|source| JournalError::Io { path, source })
    };
    let path = dir.join(SCRIPT);
    if !path.exists() && dir.join("edits.jsonl").exists() {
        return Err(JournalError::Older {
            path: dir.to_path_buf(),
        });
    }
    let photo = read(PHOTO)?;
    let meta: ClientMeta = serde_json::from_slice(&read(CLIENT)?).map_err(|e| JournalError::Io {
        path: dir.join(CLIENT),
        source: io::Error::new(io::ErrorKind::InvalidData, e),
    })?;
    let text = read(SCRIPT)?;
    let script_error = |source| JournalError::Script {
        path: path.clone(),
        source,
    };
    let text = String::from_utf8(text).map_err(|e| JournalError::Io {
        path: path.clone(),
        source: io::Error::new(io::ErrorKind::InvalidData, e),
    })?;
    let clean = whole_appends(&text).map_err(script_error)?;
    // Rewrite without what a crash cut, so appends start on a fresh line.
    if clean.len() != text.len() {
        // Through a new file: a crash during the rewrite leaves one whole.
        let new = dir.join(format!("{SCRIPT}.new"));
        write_synced(&new, clean.as_bytes())?;
        fs::rename(&new, &path).map_err(|source| JournalError::Io {
            path: path.clone(),
            source,
        })?;
        sync_dir(dir)?;
    }
    let script = caric_session::parse(clean, dir).map_err(script_error)?;
    let mut reader = ScriptReader::new(clean.as_bytes());
    reader.by_ref().try_for_each(|r| r.map(drop)).map_err(script_error)?;
    let sequence = reader.into_sequence();
    if script.photo.sha256 != sha256_hex(&photo) {
        let message = format!(
            "the photo's sha256 is {}, its script says {}",
            sha256_hex(&photo),
            script.photo.sha256
        );
        return Err(JournalError::Io {
            path: dir.join(PHOTO),
            source: io::Error::new(io::ErrorKind::InvalidData, message),
        });
    }
    let file = OpenOptions::new()
        .append(true)
        .open(&path)
        .map_err(|source| JournalError::Io {
            path: path.clone(),
            source,
        })?;
    let count = script
        .events
        .iter()
        .filter(|e| !matches!(e, Event::Exaggerate { .. }))
        .count() as u64;
    let journal = SessionJournal {
        dir: dir.to_path_buf(),
        script: Box::new(file),
        clock_ms: sequence.clock(),
        sequence,
        since: Instant::now(),
        count,
        bytes: clean.len() as u64,
        broken: false,
    };
    Ok(JournalledSession {
        id,
        meta,
        photo,
        script,
        journal,
    })
}

/// The part of a journal's `text` that whole appends wrote: every append
/// ends with a line ending, so what follows the last one was never
/// acknowledged, and nor was a stroke begun and not ended. Any other error
/// is the journal's.
fn whole_appends(text: &str) -> Result<&str, ScriptError> {
    let text = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    match caric_session::parse(text, Path::new("")) {
        Err(ScriptError::UnterminatedStroke { line }) => {
            let cut = text.split_inclusive('\n').take(line - 1).map(str::len).sum();
            Ok(&text[..cut])
        }
        Err(e) => Err(e),
        Ok(_) => Ok(text),
    }
}

fn create_private_dir(path: &Path) -> Result<(), JournalError> {
    let mut builder = fs::DirBuilder::new();
    builder.recursive(true);
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(path).map_err(|source| JournalError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), JournalError> {
    let io = |source| JournalError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = File::create(path).map_err(io)?;
    file.write_all(bytes).map_err(io)?;
    file.sync_all().map_err(io)
}

fn sync_dir(dir: &Path) -> Result<(), JournalError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|source| JournalError::Io {
            path: dir.to_path_buf(),
            source,
        })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use caric_session::{EarOutlines, PenSample, RecordedStroke, Tool, View};
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh directory under the system's temporary one.
    pub(crate) fn scratch(name: &str) -> PathBuf {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "caricd-{name}-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    /// The edits file on a disk that fills up: the next `failures` appends
    /// write half their bytes and fail; cutting the file back works unless
    /// `stuck`.
    #[derive(Debug)]
    struct FullDisk {
        file: File,
        failures: usize,
        stuck: bool,
    }

    impl ScriptFile for FullDisk {
        fn append(&mut self, bytes: &[u8]) -> io::Result<()> {
            if self.failures == 0 {
                return self.file.append(bytes);
            }
            self.failures -= 1;
            self.file.write_all(&bytes[..bytes.len() / 2])?;
            Err(io::Error::new(io::ErrorKind::StorageFull, "no space left on device"))
        }

        fn truncate(&mut self, len: u64) -> io::Result<()> {
            if self.stuck {
                Err(io::Error::other("the disk is gone"))
            } else {
                self.file.truncate(len)
            }
        }
    }

    impl SessionJournal {
        /// This journal, its next `failures` appends failing as on a full
        /// disk (and their cutting back too if `stuck`).
        pub(crate) fn on_full_disk(&mut self, failures: usize, stuck: bool) {
            let file = OpenOptions::new()
                .append(true)
                .open(self.dir.join(SCRIPT))
                .expect("the script opens");
            self.script = Box::new(FullDisk { file, failures, stuck });
        }
    }

    #[test]
    fn client_meta_reads_journals_from_before_warp_fields_and_keeps_the_kind() {
        let jpeg = PreviewRequest {
            width: 455,
            height: 568,
            kind: PreviewKind::Jpeg,
            mesh: false,
            region: None,
        };
        let old = r#"{"token":"t","preview":[455,568]}"#;
        assert_eq!(serde_json::from_str::<ClientMeta>(old).unwrap().preview(), Some(jpeg));
        assert_eq!(
            serde_json::to_string(&ClientMeta::new("t".into(), Some(jpeg))).unwrap(),
            old
        );
        let field = ClientMeta::new(
            "t".into(),
            Some(PreviewRequest {
                kind: PreviewKind::WarpField,
                mesh: true,
                region: Some([10.0, 20.0, 300.0, 400.5]),
                ..jpeg
            }),
        );
        let back: ClientMeta = serde_json::from_slice(&serde_json::to_vec(&field).unwrap()).unwrap();
        assert_eq!(back.preview(), field.preview());
        assert_eq!(ClientMeta::new("t".into(), None).preview(), None);
    }

    fn meta() -> ClientMeta {
        ClientMeta::new("t".into(), None)
    }

    const FACE: JournalFace = JournalFace {
        index: 0,
        bbox: [1.0, 2.0, 3.0, 4.0],
    };

    /// A stroke of two samples from `x`, its client's times from `t0`.
    fn stroke_at(x: f32, t0: f64) -> Event {
        let sample = |dx: f32, t_ms| PenSample {
            t_ms,
            x: x + dx,
            y: 10.0,
            pressure: 0.5,
        };
        Event::Stroke(RecordedStroke {
            tool: Tool::Draw,
            view: View::Front,
            t_begin: t0,
            t_end: t0 + 16.0,
            samples: vec![sample(0.0, t0), sample(5.0, t0 + 16.0)],
        })
    }

    fn stroke(x: f32) -> Event {
        stroke_at(x, 0.0)
    }

    /// The first x of each stroke.
    fn xs(script: &SessionScript) -> Vec<f32> {
        script
            .events
            .iter()
            .filter_map(|e| match e {
                Event::Stroke(s) => Some(s.samples[0].x),
                _ => None,
            })
            .collect()
    }

    /// The journal at `root`, with one session of strokes at `xs`.
    fn journal_with(root: &Path, xs: &[f32]) -> (Journal, Key, PathBuf) {
        let journal = Journal::open(root).unwrap();
        let id = Key::random().unwrap();
        let mut session = journal.create(id, &meta(), b"photo bytes", FACE).unwrap();
        let events: Vec<Event> = xs.iter().map(|&x| stroke(x)).collect();
        session.append(&events).unwrap();
        (journal, id, root.join(id.to_string()))
    }

    fn restore_one(journal: &Journal) -> JournalledSession {
        let (mut restored, failed) = journal.restore_all().unwrap();
        assert!(
            failed.is_empty(),
            "{:?}",
            failed.iter().map(ToString::to_string).collect::<Vec<_>>()
        );
        assert_eq!(restored.len(), 1);
        restored.remove(0)
    }

    #[test]
    fn a_session_reads_back_as_written() {
        let root = scratch("journal");
        let (journal, id, _) = journal_with(&root, &[1.0, 2.0, 3.0]);
        let r = restore_one(&journal);
        assert_eq!(
            (r.id, r.photo.as_slice(), r.script.face, r.script.face_box),
            (id, &b"photo bytes"[..], 0, Some(FACE.bbox))
        );
        assert_eq!(xs(&r.script), [1.0, 2.0, 3.0]);
        assert_eq!(r.journal.count(), 3);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_torn_last_line_is_dropped_and_the_next_append_starts_a_fresh_line() {
        let root = scratch("journal");
        let (journal, _, dir) = journal_with(&root, &[1.0, 2.0]);
        let path = dir.join(SCRIPT);
        let torn = &stroke(3.0).to_records()[0].to_line()[..20];
        OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap()
            .write_all(torn.as_bytes())
            .unwrap();
        let mut r = restore_one(&journal);
        assert_eq!(xs(&r.script), [1.0, 2.0]);
        assert!(
            !dir.join("session.jsonl.new").exists(),
            "the rewrite's file is renamed into place"
        );
        r.journal.append(&[stroke(4.0)]).unwrap();
        drop(r);
        assert_eq!(xs(&restore_one(&journal).script), [1.0, 2.0, 4.0]);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_stroke_a_crash_cut_before_its_end_is_dropped() {
        let root = scratch("journal");
        let (journal, _, dir) = journal_with(&root, &[1.0, 2.0]);
        let path = dir.join(SCRIPT);
        // Whole lines of an append that did not finish: a stroke's begin and
        // one sample.
        let cut: String = stroke_at(3.0, 1e6).to_records()[..2]
            .iter()
            .map(|r| r.to_line() + "\n")
            .collect();
        OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap()
            .write_all(cut.as_bytes())
            .unwrap();
        let mut r = restore_one(&journal);
        assert_eq!((xs(&r.script), r.journal.count()), (vec![1.0, 2.0], 2));
        r.journal.append(&[stroke(4.0)]).unwrap();
        drop(r);
        assert_eq!(xs(&restore_one(&journal).script), [1.0, 2.0, 4.0]);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn the_journal_is_a_session_script_on_the_sessions_clock() {
        let root = scratch("journal");
        let journal = Journal::open(&root).unwrap();
        let id = Key::random().unwrap();
        let mut session = journal.create(id, &meta(), b"photo bytes", FACE).unwrap();
        let ear = EarOutlines {
            traced: vec![[1.0, 2.0], [3.0, 4.0]],
            redrawn: vec![[1.5, 2.0], [3.5, 4.0]],
        };
        // A page's clock at 5 s, then a reloaded page's, restarted at 0.
        session
            .append(&[stroke_at(1.0, 5000.0), Event::Exaggerate { t: 0.0 }])
            .unwrap();
        session
            .append(&[
                Event::Mouth {
                    t: 0.0,
                    template: Some("obama".into()),
                },
                Event::Ear {
                    t: 0.0,
                    outlines: Some(ear.clone()),
                },
            ])
            .unwrap();
        session
            .append(&[
                stroke_at(2.0, 10.0),
                Event::View {
                    t: 0.0,
                    view: View::Side,
                },
                Event::Exaggerate { t: 0.0 },
            ])
            .unwrap();
        assert_eq!(session.count(), 5, "the exaggerations are not edits");
        drop(session);

        // It reads as a script on its own, the photo beside it.
        let script = caric_session::read(&root.join(id.to_string()).join(SCRIPT)).unwrap();
        assert_eq!(
            (script.face, script.face_box, script.photo.written.as_str()),
            (0, Some(FACE.bbox), PHOTO)
        );
        assert!(script.marks_exaggerations());
        let kinds: Vec<&str> = script.to_records()[4..].iter().map(Record::kind).collect();
        assert_eq!(
            kinds[..5],
            ["stroke_begin", "sample", "sample", "stroke_end", "exaggerate"]
        );
        assert_eq!(
            kinds[5..],
            [
                "mouth",
                "ear",
                "stroke_begin",
                "sample",
                "sample",
                "stroke_end",
                "view",
                "exaggerate"
            ]
        );
        let Event::Ear { outlines, .. } = &script.events[3] else {
            panic!("{:?}", script.events[3])
        };
        assert_eq!(outlines.as_ref(), Some(&ear));
        // Times never go back, though the page's clock did, and a stroke
        // keeps its samples' interval.
        let times: Vec<f64> = script.events.iter().map(Event::t).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
        for e in &script.events {
            if let Event::Stroke(s) = e {
                assert_eq!(s.samples[1].t_ms - s.samples[0].t_ms, 16.0);
            }
        }
        // Restored, it goes on from where its clock was.
        let mut r = restore_one(&journal);
        assert_eq!(r.script.events, script.events);
        r.journal.append(&[Event::Undo { t: 0.0 }]).unwrap();
        drop(r);
        let again = restore_one(&journal).script;
        assert!(again.events.last().unwrap().t() >= times[times.len() - 1]);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_journal_of_an_older_caricd_is_set_aside_as_such() {
        let root = scratch("journal");
        let (journal, _, dir) = journal_with(&root, &[1.0]);
        fs::rename(dir.join(SCRIPT), dir.join("edits.jsonl")).unwrap();
        let (restored, failed) = journal.restore_all().unwrap();
        assert!(restored.is_empty());
        assert!(matches!(&failed[..], [JournalError::Older { .. }]), "{failed:?}");
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_corrupt_middle_line_or_a_missing_file_sets_the_session_aside_and_the_others_restore() {
        let root = scratch("journal");
        let (journal, _, corrupt) = journal_with(&root, &[1.0, 2.0, 3.0]);
        let path = corrupt.join(SCRIPT);
        let text = String::from_utf8(fs::read(&path).unwrap()).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        // The first stroke's first sample (line 6, after the preamble's
        // four lines and its stroke_begin).
        lines[5] = "{\"sample\":";
        fs::write(&path, lines.join("\n") + "\n").unwrap();
        let (_, _, missing) = journal_with(&root, &[5.0]);
        fs::remove_file(missing.join(CLIENT)).unwrap();
        let (_, good_id, _) = journal_with(&root, &[7.0]);

        let (restored, failed) = journal.restore_all().unwrap();
        assert_eq!(restored.iter().map(|r| r.id).collect::<Vec<_>>(), [good_id]);
        assert_eq!(failed.len(), 2);
        assert!(
            failed
                .iter()
                .any(|e| matches!(e, JournalError::Script { source, .. } if source.line() == Some(6))),
            "{failed:?}"
        );
        assert!(
            failed
                .iter()
                .any(|e| matches!(e, JournalError::Io { path, .. } if path.ends_with(CLIENT))),
            "{failed:?}"
        );
        // Left where they are, for an operator to look at.
        assert!(path.exists() && missing.join("photo").exists());
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn set_aside_sessions_are_removed_after_their_retention_and_the_others_kept() {
        let root = scratch("journal");
        let (journal, old, old_dir) = journal_with(&root, &[1.0]);
        let (_, recent, _) = journal_with(&root, &[2.0]);
        let (_, serving, serving_dir) = journal_with(&root, &[3.0]);
        let week_ago = SystemTime::now() - Duration::from_secs(8 * 24 * 3600);
        for dir in [&old_dir, &serving_dir] {
            for entry in fs::read_dir(dir).unwrap() {
                File::options()
                    .write(true)
                    .open(entry.unwrap().path())
                    .unwrap()
                    .set_modified(week_ago)
                    .unwrap();
            }
            File::open(dir).unwrap().set_modified(week_ago).unwrap();
        }
        let (removed, failed) = journal.remove_set_aside(&HashSet::from([serving]), Duration::from_secs(7 * 24 * 3600));
        assert!(failed.is_empty(), "{failed:?}");
        assert_eq!(removed, [old]);
        assert!(!old_dir.exists() && serving_dir.exists() && root.join(recent.to_string()).exists());
        fs::remove_dir_all(root).unwrap();
    }

    /// A journal with one session of one stroke, read back, and that
    /// session's journal on a full disk (that cannot be cut back if `stuck`):
    /// the scratch root, the journal, the session's directory and journal.
    fn on_full_disk(stuck: bool) -> (PathBuf, Journal, PathBuf, SessionJournal) {
        let root = scratch("journal");
        let (journal, _, dir) = journal_with(&root, &[1.0]);
        let mut session = restore_one(&journal).journal;
        session.on_full_disk(1, stuck);
        (root, journal, dir, session)
    }

    #[test]
    fn a_failed_append_leaves_nothing_of_itself_and_the_next_one_lands() {
        let (root, journal, _, mut session) = on_full_disk(false);
        let err = session.append(&[stroke(2.0), stroke(3.0)]).unwrap_err();
        assert!(
            matches!(&err, JournalError::Io { source, .. } if source.kind() == io::ErrorKind::StorageFull),
            "{err}"
        );
        assert_eq!(session.count(), 1);
        session.append(&[stroke(4.0)]).unwrap();
        drop(session);
        assert_eq!(xs(&restore_one(&journal).script), [1.0, 4.0]);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_journal_that_cannot_be_cut_back_refuses_every_later_append() {
        let (root, journal, dir, mut session) = on_full_disk(true);
        session.append(&[stroke(2.0)]).unwrap_err();
        let len = fs::metadata(dir.join(SCRIPT)).unwrap().len();
        let err = session.append(&[stroke(3.0)]).unwrap_err();
        assert!(err.to_string().contains("could not be taken back"), "{err}");
        assert_eq!(
            fs::metadata(dir.join(SCRIPT)).unwrap().len(),
            len,
            "nothing more is written"
        );
        // What is on disk is what was accepted, and the torn half-line goes
        // at the next start.
        drop(session);
        assert_eq!(xs(&restore_one(&journal).script), [1.0]);
        fs::remove_dir_all(root).unwrap();
    }
}
