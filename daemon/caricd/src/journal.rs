//! The sessions' journal: so that a crash or a restart loses no accepted
//! edit. One directory a session, named by its id:
//!
//! - `photo`: the encoded photo as the client sent it;
//! - `session.json`: its token, face and preview size;
//! - `edits.jsonl`: every accepted edit, one JSON object a line, each
//!   flagged with whether the pipeline exaggerated after it (several edits
//!   may share one exaggeration), synced to disk before the edit is
//!   answered.
//!
//! A session restored from it replays the same edits with the same
//! exaggerations, so its M_c is the one its client last saw.

use std::collections::HashSet;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use caric_stages::refinement::EarOutlines;
use caric_stages::sketch::{Tool, View};
use serde::{Deserialize, Serialize};

use crate::key::Key;

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("journal {path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("journal {path}, line {line}: {message}")]
    Corrupt { path: PathBuf, line: usize, message: String },
}

/// What a session was opened with.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Meta {
    pub token: String,
    pub face_index: u32,
    /// The face's detector box, which finds it again where a newer shapeRec
    /// numbers the faces differently (absent in journals written before).
    #[serde(default)]
    pub face_box: Option<[f32; 4]>,
    pub preview: Option<(u32, u32)>,
}

/// One accepted edit and whether the pipeline exaggerated after it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Entry {
    pub edit: Edit,
    pub exaggerated: bool,
}

impl Entry {
    /// The entry as its journal line, newline included.
    pub fn line(&self) -> Vec<u8> {
        let mut line = serde_json::to_vec(self).expect("Entry serializes");
        line.push(b'\n');
        line
    }
}

/// A `DrawEdit` as written: samples as `[x, y, pressure, t_ms]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Edit {
    Stroke { view: View, tool: Tool, samples: Vec<(f32, f32, f32, f64)> },
    View(View),
    Undo,
    Redo,
    /// A mouth template's id; empty for none.
    Mouth(String),
    Ear(Option<EarOutlines>),
}

/// The journal's directory.
#[derive(Debug, Clone)]
pub struct Journal {
    root: PathBuf,
}

/// A session's journal, open for appending.
#[derive(Debug)]
pub struct SessionJournal {
    dir: PathBuf,
    edits: Box<dyn EditsFile>,
    /// Accepted edits written so far, and their bytes.
    count: u64,
    bytes: u64,
    /// A failed append could not be cut off.
    broken: bool,
}

/// A session read back from the journal.
pub struct Restored {
    pub id: Key,
    pub meta: Meta,
    pub photo: Vec<u8>,
    pub entries: Vec<Entry>,
    pub journal: SessionJournal,
}

impl Journal {
    /// The journal at `root`, made (private to this user) if missing.
    pub fn open(root: &Path) -> Result<Self, JournalError> {
        create_private_dir(root)?;
        Ok(Self { root: root.to_path_buf() })
    }

    /// Starts session `id`'s journal with its photo and `meta`.
    pub fn create(&self, id: Key, meta: &Meta, photo: &[u8]) -> Result<SessionJournal, JournalError> {
        let dir = self.root.join(id.to_string());
        create_private_dir(&dir)?;
        sync_dir(&self.root)?;
        write_synced(&dir.join("photo"), photo)?;
        let json = serde_json::to_vec(meta).expect("Meta serializes");
        write_synced(&dir.join("session.json"), &json)?;
        let path = dir.join("edits.jsonl");
        let edits = OpenOptions::new().append(true).create(true).open(&path).map_err(|source| JournalError::Io { path, source })?;
        sync_dir(&dir)?;
        Ok(SessionJournal { dir, edits: Box::new(edits), count: 0, bytes: 0, broken: false })
    }

    /// Every session in the journal; those that cannot be read are
    /// reported and left where they are.
    pub fn restore_all(&self) -> Result<(Vec<Restored>, Vec<JournalError>), JournalError> {
        let io = |source| JournalError::Io { path: self.root.clone(), source };
        let mut restored = Vec::new();
        let mut failed = Vec::new();
        for dir in fs::read_dir(&self.root).map_err(io)? {
            let dir = dir.map_err(io)?.path();
            let Some(id) = dir.file_name().and_then(|n| n.to_str()).and_then(Key::parse) else { continue };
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
        let io = |path: &Path, source| JournalError::Io { path: path.to_path_buf(), source };
        let (mut removed, mut failed) = (Vec::new(), Vec::new());
        let dirs = match fs::read_dir(&self.root) {
            Ok(dirs) => dirs,
            Err(e) => return (removed, vec![io(&self.root, e)]),
        };
        for dir in dirs.flatten().map(|d| d.path()) {
            let Some(id) = dir.file_name().and_then(|n| n.to_str()).and_then(Key::parse) else { continue };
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
    /// Appends `entries` and syncs them to disk, all or none: a failed
    /// append is cut off again, so the file holds only what was answered
    /// as accepted. If even that fails, the journal refuses every later
    /// append (its end is no longer known).
    pub fn append(&mut self, entries: &[Entry]) -> Result<(), JournalError> {
        if entries.is_empty() {
            return Ok(());
        }
        let path = self.dir.join("edits.jsonl");
        if self.broken {
            let message = "an earlier append failed and could not be taken back".to_string();
            return Err(JournalError::Io { path, source: io::Error::other(message) });
        }
        let mut text = Vec::new();
        for entry in entries {
            text.extend(entry.line());
        }
        if let Err(source) = self.edits.append(&text) {
            self.broken = self.edits.truncate(self.bytes).is_err();
            return Err(JournalError::Io { path, source });
        }
        self.count += entries.len() as u64;
        self.bytes += text.len() as u64;
        Ok(())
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
        fs::remove_dir_all(&self.dir).map_err(|source| JournalError::Io { path: self.dir.clone(), source })
    }
}

/// Where a session's edits are appended: the file, or in tests one that
/// fails as a full disk does.
trait EditsFile: Send + std::fmt::Debug {
    /// Writes `bytes` at the end and syncs them.
    fn append(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Cuts the file to `len` bytes and syncs it.
    fn truncate(&mut self, len: u64) -> io::Result<()>;
}

/// Opened for appending: once cut, the next write goes to the new end.
impl EditsFile for File {
    fn append(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.write_all(bytes)?;
        self.sync_data()
    }

    fn truncate(&mut self, len: u64) -> io::Result<()> {
        self.set_len(len)?;
        self.sync_data()
    }
}

fn read_session(id: Key, dir: &Path) -> Result<Restored, JournalError> {
    let read = |name: &str| {
        let path = dir.join(name);
        fs::read(&path).map_err(|source| JournalError::Io { path, source })
    };
    let photo = read("photo")?;
    let meta: Meta = serde_json::from_slice(&read("session.json")?)
        .map_err(|e| JournalError::Corrupt { path: dir.join("session.json"), line: 1, message: e.to_string() })?;
    let path = dir.join("edits.jsonl");
    let text = read("edits.jsonl")?;
    let mut entries = Vec::new();
    let lines: Vec<&[u8]> = text.split(|&b| b == b'\n').filter(|l| !l.is_empty()).collect();
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_slice::<Entry>(line) {
            Ok(entry) => entries.push(entry),
            // A crash in the middle of an append leaves its last line cut:
            // that edit was never answered, so it was never accepted.
            Err(_) if i + 1 == lines.len() && !text.ends_with(b"\n") => break,
            Err(e) => return Err(JournalError::Corrupt { path, line: i + 1, message: e.to_string() }),
        }
    }
    // Rewrite without a cut last line, so appends start on a fresh line.
    let clean: Vec<u8> = entries.iter().flat_map(Entry::line).collect();
    if clean != text {
        // Through a new file: a crash during the rewrite leaves one whole.
        let new = dir.join("edits.jsonl.new");
        write_synced(&new, &clean)?;
        fs::rename(&new, &path).map_err(|source| JournalError::Io { path: path.clone(), source })?;
        sync_dir(dir)?;
    }
    let edits = OpenOptions::new().append(true).open(&path).map_err(|source| JournalError::Io { path: path.clone(), source })?;
    let (count, bytes) = (entries.len() as u64, clean.len() as u64);
    Ok(Restored { id, meta, photo, entries, journal: SessionJournal { dir: dir.to_path_buf(), edits: Box::new(edits), count, bytes, broken: false } })
}

fn create_private_dir(path: &Path) -> Result<(), JournalError> {
    let mut builder = fs::DirBuilder::new();
    builder.recursive(true);
    #[cfg(unix)]
    std::os::unix::fs::DirBuilderExt::mode(&mut builder, 0o700);
    builder.create(path).map_err(|source| JournalError::Io { path: path.to_path_buf(), source })
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), JournalError> {
    let io = |source| JournalError::Io { path: path.to_path_buf(), source };
    let mut file = File::create(path).map_err(io)?;
    file.write_all(bytes).map_err(io)?;
    file.sync_all().map_err(io)
}

fn sync_dir(dir: &Path) -> Result<(), JournalError> {
    File::open(dir).and_then(|d| d.sync_all()).map_err(|source| JournalError::Io { path: dir.to_path_buf(), source })
}


#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh directory under the system's temporary one.
    pub(crate) fn scratch(name: &str) -> PathBuf {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!("caricd-{name}-{}-{}", std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed)));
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

    impl EditsFile for FullDisk {
        fn append(&mut self, bytes: &[u8]) -> io::Result<()> {
            if self.failures == 0 {
                return self.file.append(bytes);
            }
            self.failures -= 1;
            self.file.write_all(&bytes[..bytes.len() / 2])?;
            Err(io::Error::new(io::ErrorKind::StorageFull, "no space left on device"))
        }

        fn truncate(&mut self, len: u64) -> io::Result<()> {
            if self.stuck { Err(io::Error::other("the disk is gone")) } else { self.file.truncate(len) }
        }
    }

    impl SessionJournal {
        /// This journal, its next `failures` appends failing as on a full
        /// disk (and their cutting back too if `stuck`).
        pub(crate) fn on_full_disk(&mut self, failures: usize, stuck: bool) {
            let file = OpenOptions::new().append(true).open(self.dir.join("edits.jsonl")).expect("the edits file opens");
            self.edits = Box::new(FullDisk { file, failures, stuck });
        }
    }

    fn meta() -> Meta {
        Meta { token: "t".into(), face_index: 0, face_box: Some([1.0, 2.0, 3.0, 4.0]), preview: None }
    }

    fn stroke(x: f32) -> Entry {
        let samples = vec![(x, 10.0, 0.5, 0.0), (x + 5.0, 12.0, 0.5, 16.0)];
        Entry { edit: Edit::Stroke { view: View::Front, tool: Tool::Draw, samples }, exaggerated: true }
    }

    fn xs(entries: &[Entry]) -> Vec<f32> {
        entries
            .iter()
            .map(|e| match &e.edit {
                Edit::Stroke { samples, .. } => samples[0].0,
                _ => f32::NAN,
            })
            .collect()
    }

    /// The journal at `root`, with one session of strokes at `xs`.
    fn journal_with(root: &Path, xs: &[f32]) -> (Journal, Key, PathBuf) {
        let journal = Journal::open(root).unwrap();
        let id = Key::random().unwrap();
        let mut session = journal.create(id, &meta(), b"photo bytes").unwrap();
        let entries: Vec<Entry> = xs.iter().map(|&x| stroke(x)).collect();
        session.append(&entries).unwrap();
        (journal, id, root.join(id.to_string()))
    }

    fn restore_one(journal: &Journal) -> Restored {
        let (mut restored, failed) = journal.restore_all().unwrap();
        assert!(failed.is_empty(), "{:?}", failed.iter().map(ToString::to_string).collect::<Vec<_>>());
        assert_eq!(restored.len(), 1);
        restored.remove(0)
    }

    #[test]
    fn a_session_reads_back_as_written() {
        let root = scratch("journal");
        let (journal, id, _) = journal_with(&root, &[1.0, 2.0, 3.0]);
        let r = restore_one(&journal);
        assert_eq!((r.id, r.photo.as_slice(), r.meta.face_box), (id, &b"photo bytes"[..], Some([1.0, 2.0, 3.0, 4.0])));
        assert_eq!(xs(&r.entries), [1.0, 2.0, 3.0]);
        assert_eq!(r.journal.count(), 3);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_torn_last_line_is_dropped_and_the_next_append_starts_a_fresh_line() {
        let root = scratch("journal");
        let (journal, _, dir) = journal_with(&root, &[1.0, 2.0]);
        let path = dir.join("edits.jsonl");
        let torn = &stroke(3.0).line()[..20];
        OpenOptions::new().append(true).open(&path).unwrap().write_all(torn).unwrap();
        let mut r = restore_one(&journal);
        assert_eq!(xs(&r.entries), [1.0, 2.0]);
        assert!(!dir.join("edits.jsonl.new").exists(), "the rewrite's file is renamed into place");
        r.journal.append(&[stroke(4.0)]).unwrap();
        drop(r);
        assert_eq!(xs(&restore_one(&journal).entries), [1.0, 2.0, 4.0]);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_corrupt_middle_line_or_a_missing_file_sets_the_session_aside_and_the_others_restore() {
        let root = scratch("journal");
        let (journal, _, corrupt) = journal_with(&root, &[1.0, 2.0, 3.0]);
        let path = corrupt.join("edits.jsonl");
        let text = String::from_utf8(fs::read(&path).unwrap()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        fs::write(&path, format!("{}\n{{\"edit\":\n{}\n", lines[0], lines[2])).unwrap();
        let (_, _, missing) = journal_with(&root, &[5.0]);
        fs::remove_file(missing.join("session.json")).unwrap();
        let (_, good_id, _) = journal_with(&root, &[7.0]);

        let (restored, failed) = journal.restore_all().unwrap();
        assert_eq!(restored.iter().map(|r| r.id).collect::<Vec<_>>(), [good_id]);
        assert_eq!(failed.len(), 2);
        assert!(failed.iter().any(|e| matches!(e, JournalError::Corrupt { line: 2, .. })), "{failed:?}");
        assert!(failed.iter().any(|e| matches!(e, JournalError::Io { path, .. } if path.ends_with("session.json"))), "{failed:?}");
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
                File::options().write(true).open(entry.unwrap().path()).unwrap().set_modified(week_ago).unwrap();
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
        assert!(matches!(&err, JournalError::Io { source, .. } if source.kind() == io::ErrorKind::StorageFull), "{err}");
        assert_eq!(session.count(), 1);
        session.append(&[stroke(4.0)]).unwrap();
        drop(session);
        assert_eq!(xs(&restore_one(&journal).entries), [1.0, 4.0]);
        fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn a_journal_that_cannot_be_cut_back_refuses_every_later_append() {
        let (root, journal, dir, mut session) = on_full_disk(true);
        session.append(&[stroke(2.0)]).unwrap_err();
        let len = fs::metadata(dir.join("edits.jsonl")).unwrap().len();
        let err = session.append(&[stroke(3.0)]).unwrap_err();
        assert!(err.to_string().contains("could not be taken back"), "{err}");
        assert_eq!(fs::metadata(dir.join("edits.jsonl")).unwrap().len(), len, "nothing more is written");
        // What is on disk is what was accepted, and the torn half-line goes
        // at the next start.
        drop(session);
        assert_eq!(xs(&restore_one(&journal).entries), [1.0]);
        fs::remove_dir_all(root).unwrap();
    }
}
