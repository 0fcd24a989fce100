//! Why a script could not be read, or a record not written.

use std::io;
use std::path::PathBuf;

use crate::HEADER_LINE;

/// Why a script could not be read, or a record not written.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// The script file itself could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// Reading or writing the stream failed.
    #[error("line {line}: {source}")]
    Stream {
        line: usize,
        #[source]
        source: io::Error,
    },
    /// Not JSON, not an object, a repeated or unknown key, a wrong type.
    #[error("line {line}: {message}")]
    Syntax { line: usize, message: String },
    /// Well-formed, but a value is out of range (a negative time, a pressure
    /// above 1, a malformed hash, a stroke without points).
    #[error("line {line}: {message}")]
    Value { line: usize, message: String },
    /// A record where the order rules do not allow it.
    #[error("line {line}: {message}")]
    Order { line: usize, message: String },
    /// The first line is not a session header.
    #[error("line {line}: expected the session header {HEADER_LINE}{}", if found.is_empty() { String::new() } else { format!(" ({found})") })]
    MissingHeader { line: usize, found: String },
    /// A header of another version.
    #[error("line {line}: session format version {found} is not supported; this reader supports versions 1 and 2")]
    UnsupportedVersion { line: usize, found: String },
    /// A time earlier than the one before it.
    #[error(
        "line {line}: time {t} ms is earlier than {previous} ms, the time reached at line {previous_line}; times must never decrease"
    )]
    TimeBackwards {
        line: usize,
        t: f64,
        previous: f64,
        previous_line: usize,
    },
    /// The file ends inside the stroke begun at `line`.
    #[error("line {line}: the stroke begun here never ends (the file ends inside it)")]
    UnterminatedStroke { line: usize },
    /// The photo named at `line` could not be read.
    #[error("line {line}: cannot read the photo {}: {source}", path.display())]
    PhotoUnreadable {
        line: usize,
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// The photo named at `line` is not the one the script was made on.
    #[error("line {line}: the photo {} has sha256 {actual}, but the script says {expected}", path.display())]
    PhotoHash {
        line: usize,
        path: PathBuf,
        expected: String,
        actual: String,
    },
}

impl ScriptError {
    /// The script line the error is about, if it is about one.
    pub fn line(&self) -> Option<usize> {
        match self {
            ScriptError::Io { .. } => None,
            ScriptError::Stream { line, .. }
            | ScriptError::Syntax { line, .. }
            | ScriptError::Value { line, .. }
            | ScriptError::Order { line, .. }
            | ScriptError::MissingHeader { line, .. }
            | ScriptError::UnsupportedVersion { line, .. }
            | ScriptError::TimeBackwards { line, .. }
            | ScriptError::UnterminatedStroke { line }
            | ScriptError::PhotoUnreadable { line, .. }
            | ScriptError::PhotoHash { line, .. } => Some(*line),
        }
    }
}
