//! One `Caric.Draw` stream driven by planned edits: events go out on their
//! schedule while answers are read as they come (one loop owns both, so a
//! client that sends fast never stops reading), and every answer is matched
//! to the event it names in a [`Ledger`].

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use caric_wire::connect::Connection;
use caric_wire::v1::caric_client::CaricClient;
use caric_wire::v1::client_event::Event;
use caric_wire::v1::server_event::Event as Answer;
use caric_wire::v1::{ClientEvent, End, Open, Opened, RefusalCode, ServerEvent, StageTiming, ViewCurves};
use tokio::sync::mpsc;
use tokio::time::sleep_until;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Streaming;

use crate::ClientError;
use crate::plan::{Edit, Kind, Timed};

/// When the edits go out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// As recorded: each edit at its recorded time after the first (the
    /// clock starts when the session is open), its events at their times;
    /// answers are not waited for.
    Recorded,
    /// Everything at once, answers not waited for (they may come back
    /// superseded).
    Fast,
    /// An artist who watches the screen: each edit starts when every
    /// earlier one is answered, its events then at their recorded offsets.
    AfterAnswer,
}

/// What an answer said about its event.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Applied; the curves (and the preview, unless dropped) came with it.
    Applied {
        preview_bytes: usize,
        preview_dropped: bool,
        timings: Vec<StageTiming>,
    },
    /// Applied, but a newer edit's answer carries the curves.
    Superseded {
        preview_dropped: bool,
    },
    Refused {
        code: RefusalCode,
        message: String,
    },
}

/// One answer, matched to its event.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    /// The event's index in the stream (Open is 0).
    pub index: u64,
    pub kind: Kind,
    /// From the event going out to its answer coming in.
    pub round_trip: Duration,
    pub verdict: Verdict,
}

/// The events sent on a stream and the answers to them.
#[derive(Debug)]
pub struct Ledger {
    /// Indexed by event index: its kind, when it went out, whether answered.
    sent: Vec<(Kind, Instant, bool)>,
    /// Always-answered events not answered yet.
    pending: usize,
    /// Every answer after Opened, in arrival order.
    pub replies: Vec<Reply>,
    /// The curves of both views from the last answer that carried them.
    pub curves: (ViewCurves, ViewCurves),
    /// The last preview frame that came.
    pub preview: Option<Vec<u8>>,
    /// The last applied edit was answered superseded and no answer carried
    /// its curves since (a daemon breaking the "newest wins" rule).
    pub curves_stale: bool,
}

impl Ledger {
    /// A ledger for a stream whose Open (event 0) went out at `opened_at`
    /// and was answered with `opened`.
    fn new(opened_at: Instant, opened: &Opened) -> Self {
        let curves = (
            opened.front.clone().unwrap_or_default(),
            opened.side.clone().unwrap_or_default(),
        );
        Self {
            sent: vec![(Kind::Open, opened_at, true)],
            pending: 0,
            replies: Vec::new(),
            curves,
            preview: None,
            curves_stale: false,
        }
    }

    /// Notes event `kind` going out now; its index.
    fn send(&mut self, kind: Kind) -> u64 {
        self.sent.push((kind, Instant::now(), false));
        self.pending += usize::from(kind.always_answered());
        self.sent.len() as u64 - 1
    }

    /// The oldest always-answered event still unanswered.
    fn oldest_pending(&self) -> Option<u64> {
        self.sent
            .iter()
            .position(|&(kind, _, answered)| kind.always_answered() && !answered)
            .map(|i| i as u64)
    }

    /// Matches `answer` to its event; the reply it makes.
    fn answer(&mut self, answer: Answer) -> Result<&Reply, ClientError> {
        let (index, verdict) = match answer {
            Answer::Opened(_) => return Err(ClientError::Unexpected("a second Opened".into())),
            Answer::Refused(r) => {
                let code = r.code();
                (
                    r.event_index,
                    Verdict::Refused {
                        code,
                        message: r.message,
                    },
                )
            }
            Answer::Updated(u) if u.superseded => {
                self.curves_stale = true;
                (
                    u.event_index,
                    Verdict::Superseded {
                        preview_dropped: u.preview_dropped,
                    },
                )
            }
            Answer::Updated(u) => {
                let (Some(front), Some(side)) = (u.front, u.side) else {
                    return Err(ClientError::Unexpected(format!(
                        "the answer to event {} has no curves",
                        u.event_index
                    )));
                };
                self.curves = (front, side);
                self.curves_stale = false;
                // A warp field's size, for a client that asked for those: its
                // displacements' bytes.
                let preview_bytes = u.preview_jpeg.len() + u.warp.as_ref().map_or(0, |w| 4 * w.displacement.len());
                if preview_bytes > 0 {
                    self.preview = Some(u.preview_jpeg);
                }
                (
                    u.event_index,
                    Verdict::Applied {
                        preview_bytes,
                        preview_dropped: u.preview_dropped,
                        timings: u.timings,
                    },
                )
            }
        };
        let Some((kind, at, answered)) = usize::try_from(index).ok().and_then(|i| self.sent.get_mut(i)) else {
            return Err(ClientError::Unexpected(format!(
                "an answer to event {index}, which was never sent"
            )));
        };
        if *answered {
            return Err(ClientError::Unexpected(format!("a second answer to event {index}")));
        }
        if !kind.always_answered() && !matches!(verdict, Verdict::Refused { .. }) {
            return Err(ClientError::Unexpected(format!(
                "event {index} ({}) answered as applied",
                kind.name()
            )));
        }
        *answered = true;
        self.pending -= usize::from(kind.always_answered());
        self.replies.push(Reply {
            index,
            kind: *kind,
            round_trip: at.elapsed(),
            verdict,
        });
        Ok(self.replies.last().expect("pushed above"))
    }

    /// Events sent so far, Open included.
    pub fn events_sent(&self) -> usize {
        self.sent.len()
    }

    /// Events of `kind` sent so far.
    pub fn sent_of(&self, kind: Kind) -> usize {
        self.sent.iter().filter(|s| s.0 == kind).count()
    }

    /// Answers whose verdict matches `pick`.
    pub fn count(&self, pick: impl Fn(&Verdict) -> bool) -> usize {
        self.replies.iter().filter(|r| pick(&r.verdict)).count()
    }

    /// Answers that refused their event.
    pub fn refused(&self) -> usize {
        self.count(|v| matches!(v, Verdict::Refused { .. }))
    }

    /// Edits answered as superseded.
    pub fn superseded(&self) -> usize {
        self.count(|v| matches!(v, Verdict::Superseded { .. }))
    }

    /// Answers whose preview frame the daemon dropped.
    pub fn previews_dropped(&self) -> usize {
        self.count(|v| {
            matches!(
                v,
                Verdict::Applied {
                    preview_dropped: true,
                    ..
                } | Verdict::Superseded { preview_dropped: true }
            )
        })
    }

    /// Round trips of the answers to events of `kind`, in ms, ascending.
    pub fn round_trips_ms(&self, kind: Option<Kind>) -> Vec<f64> {
        let mut ms: Vec<f64> = self
            .replies
            .iter()
            .filter(|r| kind.is_none_or(|k| r.kind == k))
            .map(|r| r.round_trip.as_secs_f64() * 1e3)
            .collect();
        ms.sort_by(f64::total_cmp);
        ms
    }
}

/// An open drawing session: its stream and ledger.
pub struct DrawSession {
    tx: mpsc::Sender<ClientEvent>,
    answers: Streaming<ServerEvent>,
    /// What the daemon answered the Open with.
    pub opened: Opened,
    /// The Open's round trip (shapeRec on the photo).
    pub open_time: Duration,
    pub ledger: Ledger,
    /// How long to wait for an outstanding answer while nothing is sent.
    answer_timeout: Duration,
}

impl DrawSession {
    /// Opens a session with `open` on a new `Draw` stream of `connection`.
    pub async fn open(connection: Connection, open: Open, answer_timeout: Duration) -> Result<Self, ClientError> {
        // Bounded: the loop below reserves room before each send, reading
        // answers meanwhile.
        let (tx, rx) = mpsc::channel(64);
        let started = Instant::now();
        tx.send(ClientEvent {
            event: Some(Event::Open(open)),
        })
        .await
        .map_err(|_| ClientError::Ended { pending: 1 })?;
        let mut answers = CaricClient::new(connection)
            .draw(ReceiverStream::new(rx))
            .await?
            .into_inner();
        let first = tokio::time::timeout(answer_timeout, answers.message())
            .await
            .map_err(|_| ClientError::NoAnswer {
                index: 0,
                seconds: answer_timeout.as_secs(),
            })??;
        match first.and_then(|e| e.event) {
            Some(Answer::Opened(opened)) => {
                let ledger = Ledger::new(started, &opened);
                Ok(Self {
                    tx,
                    answers,
                    opened,
                    open_time: started.elapsed(),
                    ledger,
                    answer_timeout,
                })
            }
            Some(Answer::Refused(r)) => Err(ClientError::OpenRefused {
                code: r.code(),
                message: r.message,
            }),
            Some(other) => Err(ClientError::Unexpected(format!("{other:?} before Opened"))),
            None => Err(ClientError::Ended { pending: 1 }),
        }
    }

    /// Sends `edits` at `pace` until every one is sent and every event that
    /// needs an answer has one; `on_reply` sees each answer as it comes.
    pub async fn run(
        &mut self,
        edits: impl IntoIterator<Item = Edit>,
        pace: Pace,
        mut on_reply: impl FnMut(&Reply),
    ) -> Result<(), ClientError> {
        let mut schedule = Schedule {
            edits: edits.into_iter(),
            current: None,
            pace,
            clock: Instant::now(),
            first_ms: None,
        };
        let Self {
            tx,
            answers,
            ledger,
            answer_timeout,
            ..
        } = self;
        let mut progress = Instant::now();
        loop {
            let now = Instant::now();
            let due = match schedule.next(ledger.pending, now) {
                Next::Due(at) => Some(at),
                Next::Blocked => None,
                Next::Done if ledger.pending == 0 => return Ok(()),
                Next::Done => None,
            };
            let give_up = progress + *answer_timeout;
            tokio::select! {
                biased;
                message = answers.message() => {
                    let answer = message?.ok_or(ClientError::Ended { pending: ledger.pending })?;
                    let answer = answer.event.ok_or_else(|| ClientError::Unexpected("an empty ServerEvent".into()))?;
                    on_reply(ledger.answer(answer)?);
                    progress = Instant::now();
                }
                permit = async { sleep_until(due.unwrap_or(now).into()).await; tx.reserve().await }, if due.is_some() => {
                    let permit = permit.map_err(|_| ClientError::Ended { pending: ledger.pending })?;
                    let timed = schedule.pop();
                    ledger.send(timed.kind);
                    permit.send(ClientEvent { event: Some(timed.event) });
                    progress = Instant::now();
                }
                () = sleep_until(give_up.into()), if due.is_none() => {
                    let index = ledger.oldest_pending().unwrap_or_default();
                    return Err(ClientError::NoAnswer { index, seconds: answer_timeout.as_secs() });
                }
            }
        }
    }

    /// Ends the session (End) and checks that the daemon ends the stream
    /// cleanly, with nothing more to say; the ledger.
    pub async fn close(self) -> Result<Ledger, ClientError> {
        let Self {
            tx,
            mut answers,
            answer_timeout,
            ledger,
            ..
        } = self;
        tx.send(ClientEvent {
            event: Some(Event::End(End {})),
        })
        .await
        .map_err(|_| ClientError::Ended {
            pending: ledger.pending,
        })?;
        drop(tx);
        let last = tokio::time::timeout(answer_timeout, answers.message())
            .await
            .map_err(|_| ClientError::Unexpected("the stream did not end after the client closed it".into()))??;
        match last {
            None => Ok(ledger),
            Some(extra) => Err(ClientError::Unexpected(format!(
                "an answer after every event was answered: {extra:?}"
            ))),
        }
    }
}

enum Next {
    /// The next event goes out at this instant.
    Due(Instant),
    /// The next edit waits for the answers before it.
    Blocked,
    /// Everything was sent.
    Done,
}

/// Which event goes out next, and when.
struct Schedule<I> {
    edits: I,
    /// The edit being sent: when it started, its events still to send.
    current: Option<(Instant, VecDeque<Timed>)>,
    pace: Pace,
    /// When the run started.
    clock: Instant,
    /// The first edit's recorded start.
    first_ms: Option<f64>,
}

impl<I: Iterator<Item = Edit>> Schedule<I> {
    fn next(&mut self, pending: usize, now: Instant) -> Next {
        if self.current.is_none() {
            if self.pace == Pace::AfterAnswer && pending > 0 {
                return Next::Blocked;
            }
            let Some(edit) = self.edits.find(|e| !e.events.is_empty()) else {
                return Next::Done;
            };
            let start = match self.pace {
                Pace::Recorded => {
                    let first = *self.first_ms.get_or_insert(edit.start_ms);
                    self.clock + ms((edit.start_ms - first).max(0.0))
                }
                Pace::Fast | Pace::AfterAnswer => now,
            };
            self.current = Some((start, edit.events.into()));
        }
        let (start, events) = self.current.as_ref().expect("set above");
        match self.pace {
            Pace::Fast => Next::Due(now),
            Pace::Recorded | Pace::AfterAnswer => Next::Due(*start + ms(events[0].at_ms.max(0.0))),
        }
    }

    /// The event [`Schedule::next`] said was due.
    fn pop(&mut self) -> Timed {
        let (_, events) = self.current.as_mut().expect("next() said an event is due");
        let timed = events.pop_front().expect("an edit being sent has an event left");
        if events.is_empty() {
            self.current = None;
        }
        timed
    }
}

fn ms(ms: f64) -> Duration {
    Duration::from_secs_f64(ms / 1e3)
}

#[cfg(test)]
mod tests {
    use caric_wire::v1::{Refused, Updated};

    use super::*;

    fn ledger() -> Ledger {
        Ledger::new(Instant::now(), &Opened::default())
    }

    fn updated(index: u64, superseded: bool) -> Answer {
        let curves = (!superseded).then(ViewCurves::default);
        let preview_jpeg = vec![1, 2, 3];
        Answer::Updated(Updated {
            event_index: index,
            front: curves.clone(),
            side: curves,
            superseded,
            preview_jpeg,
            ..Default::default()
        })
    }

    fn refused(index: u64) -> Answer {
        Answer::Refused(Refused {
            event_index: index,
            code: RefusalCode::BadStroke.into(),
            message: "no".into(),
        })
    }

    #[test]
    fn answers_are_matched_to_their_events_and_counted() {
        let mut l = ledger();
        for kind in [Kind::StrokeBegin, Kind::StrokeMove, Kind::StrokeEnd, Kind::Undo] {
            l.send(kind);
        }
        assert_eq!((l.pending, l.oldest_pending()), (2, Some(3)));
        assert!(matches!(
            l.answer(updated(3, true)).unwrap().verdict,
            Verdict::Superseded { .. }
        ));
        assert!(l.curves_stale);
        let r = l.answer(updated(4, false)).unwrap();
        assert_eq!((r.index, r.kind), (4, Kind::Undo));
        assert!(!l.curves_stale && l.preview.as_deref() == Some(&[1, 2, 3][..]));
        assert_eq!((l.pending, l.superseded(), l.refused(), l.replies.len()), (0, 1, 0, 2));
        assert_eq!(l.round_trips_ms(Some(Kind::Undo)).len(), 1);
    }

    #[test]
    fn a_refused_move_is_an_answer_but_an_applied_one_or_a_repeat_is_nonsense() {
        let mut l = ledger();
        l.send(Kind::StrokeBegin);
        l.send(Kind::StrokeMove);
        l.send(Kind::StrokeEnd);
        assert_eq!(l.answer(refused(2)).unwrap().kind, Kind::StrokeMove);
        assert_eq!(l.pending, 1, "a refused move leaves the stroke's end outstanding");
        assert!(
            l.answer(refused(2))
                .unwrap_err()
                .to_string()
                .contains("second answer to event 2")
        );
        assert!(
            l.answer(updated(1, false))
                .unwrap_err()
                .to_string()
                .contains("answered as applied")
        );
        assert!(
            l.answer(updated(9, false))
                .unwrap_err()
                .to_string()
                .contains("never sent")
        );
        assert!(l.answer(Answer::Opened(Opened::default())).is_err());
        l.answer(refused(3)).unwrap();
        assert_eq!((l.pending, l.refused()), (0, 2));
    }

    fn edit(start_ms: f64, offsets: &[f64]) -> Edit {
        let events = offsets
            .iter()
            .map(|&at_ms| Timed {
                at_ms,
                kind: Kind::Undo,
                event: Event::Undo(Default::default()),
            })
            .collect();
        Edit { start_ms, events }
    }

    #[test]
    fn the_schedule_keeps_recorded_times_and_waits_for_answers_when_asked() {
        let t0 = Instant::now();
        let edits = vec![edit(1000.0, &[0.0, 5.0]), edit(1100.0, &[0.0])];
        let mut s = Schedule {
            edits: edits.clone().into_iter(),
            current: None,
            pace: Pace::Recorded,
            clock: t0,
            first_ms: None,
        };
        let mut due = Vec::new();
        while let Next::Due(at) = s.next(7, t0) {
            due.push(at - t0);
            s.pop();
        }
        assert_eq!(due, [ms(0.0), ms(5.0), ms(100.0)]);

        let mut s = Schedule {
            edits: edits.into_iter(),
            current: None,
            pace: Pace::AfterAnswer,
            clock: t0,
            first_ms: None,
        };
        assert!(matches!(s.next(0, t0), Next::Due(at) if at == t0));
        s.pop();
        let later = t0 + ms(50.0);
        // Inside an edit the pending answers do not hold its events back.
        assert!(matches!(s.next(1, later), Next::Due(at) if at == t0 + ms(5.0)));
        s.pop();
        assert!(matches!(s.next(1, later), Next::Blocked));
        assert!(matches!(s.next(0, later), Next::Due(at) if at == later));
        s.pop();
        assert!(matches!(s.next(0, later), Next::Done));
    }
}
