//! caricd's errors and the one place they become wire answers: a refused
//! event (`Refused`, the stream goes on) or a `tonic::Status` (the call
//! ends).

use std::time::Duration;

use caric_imaging::PhotoError;
use caric_stages::ShapeRecError;
use caric_stages::onnx::OnnxError;
use caric_stages::session::{OpenError, SessionError};
use caric_stages::sketch::EditError;
use caric_wire::v1::{RefusalCode, Refused, ServerEvent, server_event};

use crate::journal::JournalError;

/// Why one client event was refused; the session is unchanged.
#[derive(Debug, thiserror::Error)]
pub enum Refusal {
    #[error("no session is open on this stream: send Open first")]
    NotOpen,
    #[error("the session is already open; open another stream for another photo")]
    AlreadyOpen,
    #[error("photo: {0}")]
    Photo(#[from] PhotoError),
    #[error("no face found in the photo")]
    NoFace,
    #[error("face {index} asked for, but the photo has {count} face(s)")]
    NoSuchFace { index: u32, count: usize },
    #[error("no face of the photo overlaps the box [{:.0}, {:.0}, {:.0}, {:.0}] asked for ({count} face(s) found)", bbox[0], bbox[1], bbox[2], bbox[3])]
    NoFaceAtBox { bbox: [f32; 4], count: usize },
    #[error("{0}")]
    BadEvent(String),
    #[error("{0}")]
    StrokeOrder(&'static str),
    #[error(transparent)]
    Session(#[from] SessionError),
    #[error("{0}")]
    Limit(String),
    #[error("shapeRec: {0}")]
    ShapeRec(#[from] ShapeRecError),
    #[error("caricInfer: {0}")]
    Infer(#[from] OnnxError),
    #[error("no such session, or a wrong token")]
    NoSession,
    #[error("internal error: {0}")]
    Internal(String),
}

impl From<OpenError> for Refusal {
    fn from(e: OpenError) -> Self {
        match e {
            OpenError::NoFace => Refusal::NoFace,
            OpenError::NoSuchFace { index, count } => Refusal::NoSuchFace {
                index: u32::try_from(index).unwrap_or(u32::MAX),
                count,
            },
            OpenError::NoFaceAtBox { bbox, count } => Refusal::NoFaceAtBox { bbox, count },
            OpenError::Session(e) => Refusal::Session(e),
        }
    }
}

impl Refusal {
    /// A journal that could not be written: the whole error (with its paths,
    /// which are the daemon's business) goes to the log, the client learns
    /// only what failed.
    pub fn journal(e: &JournalError) -> Self {
        tracing::error!("journal: {e}");
        Refusal::Internal(JOURNAL_FAILED.into())
    }

    pub fn code(&self) -> RefusalCode {
        match self {
            Refusal::NotOpen => RefusalCode::NotOpen,
            Refusal::AlreadyOpen => RefusalCode::AlreadyOpen,
            Refusal::Photo(PhotoError::TooLarge { .. }) => RefusalCode::PhotoTooLarge,
            Refusal::Photo(_) => RefusalCode::BadPhoto,
            Refusal::NoFace | Refusal::NoSuchFace { .. } | Refusal::NoFaceAtBox { .. } => RefusalCode::NoFace,
            Refusal::BadEvent(_) => RefusalCode::BadEvent,
            Refusal::StrokeOrder(_) => RefusalCode::StrokeOrder,
            Refusal::Session(SessionError::Edit(EditError::NothingToUndo)) => RefusalCode::NothingToUndo,
            Refusal::Session(SessionError::Edit(EditError::NothingToRedo)) => RefusalCode::NothingToRedo,
            Refusal::Session(SessionError::WrongView { .. } | SessionError::Stroke(_) | SessionError::Sketch(_)) => {
                RefusalCode::BadStroke
            }
            Refusal::Limit(_) => RefusalCode::Limit,
            Refusal::NoSession => RefusalCode::NoSession,
            // The pipeline's own failures (caricRecon, caricInfer, synthesis).
            Refusal::Session(_) | Refusal::ShapeRec(_) | Refusal::Infer(_) | Refusal::Internal(_) => {
                RefusalCode::Internal
            }
        }
    }

    /// The answer to event `event_index`.
    pub fn to_event(&self, event_index: u64) -> ServerEvent {
        let refused = Refused {
            event_index,
            code: self.code().into(),
            message: self.to_string(),
        };
        ServerEvent {
            event: Some(server_event::Event::Refused(refused)),
        }
    }
}

/// What a client learns of a journal that could not be written.
pub const JOURNAL_FAILED: &str = "the session's journal could not be written (the daemon's log says why)";

/// Why a call ends (or is refused whole).
#[derive(Debug, thiserror::Error)]
pub enum CallError {
    #[error("no event for {0:?}: the stream is closed (its session can be resumed until the idle timeout)")]
    Idle(Duration),
    #[error("the daemon is shutting down")]
    ShuttingDown,
    #[error("no such session, or a wrong token")]
    NoSession,
    #[error("the session has no Attach stream to deliver to (Send is for Attach sessions, while their stream is open)")]
    NotAttached,
    #[error("Send starts at event {got}, but the session's next event is {expected}")]
    OutOfOrder { expected: u64, got: u64 },
    #[error("{0}")]
    BadRequest(String),
    #[error("{0}")]
    Limit(String),
    #[error("a missing or wrong bearer token")]
    Unauthenticated,
    #[error("internal error: {0}")]
    Internal(String),
    /// A synthesis that failed: the refusal says why.
    #[error("{0}")]
    Refused(#[from] Refusal),
}

impl From<CallError> for tonic::Status {
    fn from(e: CallError) -> Self {
        use tonic::Code;
        let code = match &e {
            CallError::Idle(_) => Code::DeadlineExceeded,
            CallError::ShuttingDown => Code::Unavailable,
            CallError::NoSession => Code::NotFound,
            CallError::NotAttached | CallError::OutOfOrder { .. } => Code::FailedPrecondition,
            CallError::BadRequest(_) => Code::InvalidArgument,
            CallError::Limit(_) => Code::ResourceExhausted,
            CallError::Unauthenticated => Code::Unauthenticated,
            CallError::Internal(_) => Code::Internal,
            CallError::Refused(r) => match r.code() {
                RefusalCode::BadPhoto | RefusalCode::BadEvent | RefusalCode::NoFace => Code::InvalidArgument,
                RefusalCode::PhotoTooLarge | RefusalCode::Limit => Code::ResourceExhausted,
                RefusalCode::NoSession => Code::NotFound,
                _ => Code::Internal,
            },
        };
        tonic::Status::new(code, e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_journal_failure_tells_the_client_what_failed_but_not_where() {
        let e = JournalError::Io {
            path: "/var/lib/caricd/0123abcd/edits.jsonl".into(),
            source: std::io::Error::other("disk full"),
        };
        let refusal = Refusal::journal(&e);
        assert_eq!(refusal.code(), RefusalCode::Internal);
        let message = refusal.to_string();
        assert!(message.contains("journal could not be written"), "{message}");
        assert!(
            !message.contains("/var/lib") && !message.contains("0123abcd"),
            "{message}"
        );
    }
}
