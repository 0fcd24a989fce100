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

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use caric_stages::refinement::EarOutlines;
use caric_stages::session::SessionEvent;
use caric_stages::sketch::{PenSample, Stroke, Tool, View};
use serde::{Deserialize, Serialize};

use crate::key::Key;
use crate::pipeline::DrawEdit;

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

impl From<&DrawEdit> for Edit {
    fn from(edit: &DrawEdit) -> Self {
        match edit {
            DrawEdit::Mouth(id) => Edit::Mouth(id.clone()),
            DrawEdit::Ear(ear) => Edit::Ear(ear.clone()),
            DrawEdit::Sketch(SessionEvent::Stroke { view, stroke }) => Edit::Stroke {
                view: *view,
                tool: stroke.tool,
                samples: stroke.samples.iter().map(|s| (s.x, s.y, s.pressure, s.t_ms)).collect(),
            },
            DrawEdit::Sketch(SessionEvent::SwitchView(view)) => Edit::View(*view),
            DrawEdit::Sketch(SessionEvent::Undo) => Edit::Undo,
            DrawEdit::Sketch(SessionEvent::Redo) => Edit::Redo,
        }
    }
}

impl From<&Edit> for DrawEdit {
    fn from(edit: &Edit) -> Self {
        match edit {
            Edit::Mouth(id) => DrawEdit::Mouth(id.clone()),
            Edit::Ear(ear) => DrawEdit::Ear(ear.clone()),
            Edit::Stroke { view, tool, samples } => DrawEdit::Sketch(SessionEvent::Stroke {
                view: *view,
                stroke: Stroke {
                    tool: *tool,
                    samples: samples.iter().map(|&(x, y, pressure, t_ms)| PenSample { x, y, pressure, t_ms }).collect(),
                },
            }),
            Edit::View(view) => DrawEdit::Sketch(SessionEvent::SwitchView(*view)),
            Edit::Undo => DrawEdit::Sketch(SessionEvent::Undo),
            Edit::Redo => DrawEdit::Sketch(SessionEvent::Redo),
        }
    }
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
    edits: File,
    /// Accepted edits written so far, and their bytes.
    count: u64,
    bytes: u64,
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
        write_synced(&dir.join("photo"), photo)?;
        let json = serde_json::to_vec(meta).expect("Meta serializes");
        write_synced(&dir.join("session.json"), &json)?;
        let path = dir.join("edits.jsonl");
        let edits = File::create(&path).map_err(|source| JournalError::Io { path, source })?;
        sync_dir(&dir)?;
        Ok(SessionJournal { dir, edits, count: 0, bytes: 0 })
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
}

impl SessionJournal {
    /// Appends `entries` and syncs them to disk.
    pub fn append(&mut self, entries: &[Entry]) -> Result<(), JournalError> {
        if entries.is_empty() {
            return Ok(());
        }
        let mut text = Vec::new();
        for entry in entries {
            text.extend(entry.line());
        }
        let path = || self.dir.join("edits.jsonl");
        self.edits.write_all(&text).map_err(|source| JournalError::Io { path: path(), source })?;
        self.edits.sync_data().map_err(|source| JournalError::Io { path: path(), source })?;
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
        write_synced(&path, &clean)?;
    }
    let edits = OpenOptions::new().append(true).open(&path).map_err(|source| JournalError::Io { path: path.clone(), source })?;
    let (count, bytes) = (entries.len() as u64, clean.len() as u64);
    Ok(Restored { id, meta, photo, entries, journal: SessionJournal { dir: dir.to_path_buf(), edits, count, bytes } })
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

