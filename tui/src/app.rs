//! The console's state and the one function that changes it: every key and
//! every monitor message becomes an `Action` for `update`.

use std::collections::VecDeque;
use std::time::Duration;

use caric_wire::v1::{SessionInfo, Snapshot};

/// Events-per-second samples kept for the header's sparkline.
pub const RATE_HISTORY: usize = 120;

/// What happened: a key (already mapped), a monitor message, or time.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// The daemon's newest snapshot.
    Snapshot(Snapshot),
    /// The monitor stream failed or ended; the next try is in `retry_in`.
    Disconnected {
        error: String,
        retry_in: Duration,
        attempt: u32,
    },
    /// `elapsed` passed since the last tick.
    Tick(Duration),
    Up,
    Down,
    First,
    Last,
    /// Opens the selected session's detail.
    Open,
    /// Back to the sessions table.
    Back,
    /// The next view (Tab).
    NextView,
    Quit,
}

/// Which view fills the screen.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum View {
    Sessions,
    /// One session, by id: it stays on that session (or says it is gone)
    /// whatever the table does meanwhile.
    Detail(String),
    Stages,
}

/// The state of the monitor stream, as the header shows it.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    /// No answer yet.
    Connecting,
    /// Snapshots are arriving.
    Live,
    /// The stream broke; the monitor task tries again in `retry_in`.
    Reconnecting {
        error: String,
        retry_in: Duration,
        attempt: u32,
    },
}

/// The selected row of the sessions table: by id, so that it follows its
/// session when rows move, and by index, for when that session ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Selection {
    pub id: String,
    pub index: usize,
}

/// Everything the views draw.
#[derive(Debug, Clone, PartialEq)]
pub struct App {
    /// The daemon's address, for the header.
    pub addr: String,
    pub link: Link,
    /// The newest snapshot, its sessions in table order (by id).
    pub snapshot: Option<Snapshot>,
    /// Events per second of the last snapshots, oldest first.
    pub rates: VecDeque<f64>,
    pub view: View,
    pub selected: Option<Selection>,
    pub quit: bool,
}

impl App {
    /// A console for the daemon at `addr`, before its first snapshot.
    pub fn new(addr: impl Into<String>) -> Self {
        Self {
            addr: addr.into(),
            link: Link::Connecting,
            snapshot: None,
            rates: VecDeque::with_capacity(RATE_HISTORY),
            view: View::Sessions,
            selected: None,
            quit: false,
        }
    }

    /// The sessions table's rows, in order.
    pub fn sessions(&self) -> &[SessionInfo] {
        self.snapshot.as_ref().map_or(&[], |s| &s.sessions)
    }

    /// The session with this id, if the daemon still has it.
    pub fn session(&self, id: &str) -> Option<&SessionInfo> {
        self.sessions().iter().find(|s| s.session_id == id)
    }

    /// Selects row `index`, clamped to the table (none when it is empty).
    fn select(&mut self, index: usize) {
        let index = index.min(self.sessions().len().saturating_sub(1));
        self.selected = self.sessions().get(index).map(|s| Selection {
            id: s.session_id.clone(),
            index,
        });
    }

    /// Moves the selection by `step` rows, clamped to the table; in the
    /// detail view, the detail follows it.
    fn step(&mut self, step: isize) {
        self.select(
            self.selected
                .as_ref()
                .map_or(0, |s| s.index.saturating_add_signed(step)),
        );
        if let (View::Detail(id), Some(s)) = (&mut self.view, &self.selected) {
            id.clone_from(&s.id);
        }
    }

    fn receive(&mut self, mut snapshot: Snapshot) {
        // The daemon's order is its map's: a stable order keeps rows still.
        snapshot.sessions.sort_by(|a, b| a.session_id.cmp(&b.session_id));
        if self.rates.len() == RATE_HISTORY {
            self.rates.pop_front();
        }
        self.rates.push_back(snapshot.events_per_second);
        self.snapshot = Some(snapshot);
        self.link = Link::Live;
        // Follow the selected session to its new row; if it ended, stay on
        // the same row (clamped); with none selected, take the first.
        let index = match &self.selected {
            None => 0,
            Some(s) => self
                .sessions()
                .iter()
                .position(|i| i.session_id == s.id)
                .unwrap_or(s.index),
        };
        self.select(index);
    }
}

/// Applies one action.
pub fn update(app: &mut App, action: Action) {
    match action {
        Action::Snapshot(snapshot) => app.receive(snapshot),
        Action::Disconnected {
            error,
            retry_in,
            attempt,
        } => {
            app.link = Link::Reconnecting {
                error,
                retry_in,
                attempt,
            }
        }
        Action::Tick(elapsed) => {
            if let Link::Reconnecting { retry_in, .. } = &mut app.link {
                *retry_in = retry_in.saturating_sub(elapsed);
            }
        }
        // The stages view has no rows to select.
        Action::Up | Action::Down | Action::First | Action::Last if app.view == View::Stages => {}
        Action::Up => app.step(-1),
        Action::Down => app.step(1),
        Action::First => app.step(isize::MIN),
        Action::Last => app.step(isize::MAX),
        Action::Open => {
            if let Some(s) = &app.selected {
                app.view = View::Detail(s.id.clone());
            }
        }
        Action::Back => app.view = View::Sessions,
        Action::NextView => {
            app.view = match (&app.view, &app.selected) {
                (View::Sessions, Some(s)) => View::Detail(s.id.clone()),
                (View::Sessions, None) | (View::Detail(_), _) => View::Stages,
                (View::Stages, _) => View::Sessions,
            }
        }
        Action::Quit => app.quit = true,
    }
}
