//! A fixed daemon state for the view and update tests.

use caric_wire::v1::{SessionInfo, SessionState, Size, Snapshot, StageHistogram, StageTiming};

/// Bucket bounds of every fixture histogram, ms (+inf last).
const BOUNDS: [f64; 12] = [
    0.5,
    1.0,
    2.0,
    5.0,
    10.0,
    20.0,
    50.0,
    100.0,
    200.0,
    500.0,
    1000.0,
    f64::INFINITY,
];

pub fn session(id: &str, peer: &str) -> SessionInfo {
    SessionInfo {
        session_id: id.into(),
        peer: peer.into(),
        photo_size: Some(Size {
            width: 910,
            height: 1137,
        }),
        events: 0,
        refused: 0,
        last_timings: vec![],
        state: SessionState::Opening.into(),
        idle_ms: 120.0,
        superseded: 0,
        preview_drops: 0,
    }
}

fn timing(stage: &str, ms: f64) -> StageTiming {
    StageTiming {
        stage: stage.into(),
        ms,
    }
}

fn histogram(stage: &str, counts: [u64; 12], budget_ms: f64) -> StageHistogram {
    StageHistogram {
        stage: stage.into(),
        upper_ms: BOUNDS.to_vec(),
        counts: counts.to_vec(),
        budget_ms,
    }
}

/// Three sessions (listed out of id order, as a daemon's map would) and
/// the stages of the drawing loop.
pub fn snapshot() -> Snapshot {
    let drawing = SessionInfo {
        events: 412,
        refused: 3,
        superseded: 17,
        preview_drops: 2,
        state: SessionState::Drawing.into(),
        idle_ms: 8.0,
        last_timings: vec![
            timing("sketch", 0.42),
            timing("caricInfer", 11.8),
            timing("caricRecon", 2.1),
            timing("preview", 6.4),
        ],
        ..session("c0ffee0123456789abcdef0123456789", "192.168.1.23:50312")
    };
    let idle = SessionInfo {
        events: 95,
        state: SessionState::Idle.into(),
        idle_ms: 245_000.0,
        last_timings: vec![
            timing("sketch", 0.3),
            timing("caricInfer", 8.7),
            timing("caricRecon", 1.9),
            timing("preview", 5.0),
        ],
        ..session("7a1b2c3d4e5f60718293a4b5c6d7e8f9", "192.168.1.40:49152")
    };
    let detached = SessionInfo {
        photo_size: Some(Size {
            width: 1920,
            height: 1080,
        }),
        state: SessionState::Detached.into(),
        idle_ms: 31_400.0,
        ..session("ffee00112233445566778899aabbccdd", "127.0.0.1:40000")
    };
    Snapshot {
        unix_ms: 1_750_000_000_000,
        sessions: vec![drawing, detached, idle],
        stages: vec![
            histogram("shapeRec", [0, 0, 0, 1, 2, 0, 0, 0, 0, 0, 0, 0], 10.0),
            histogram("sketch", [300, 180, 20, 7, 0, 0, 0, 0, 0, 0, 0, 0], 1.0),
            histogram("caricInfer", [0, 0, 0, 0, 350, 150, 7, 0, 0, 0, 0, 0], 10.0),
            histogram("caricRecon", [0, 0, 400, 100, 7, 0, 0, 0, 0, 0, 0, 0], 3.0),
            histogram("preview", [0, 0, 0, 100, 400, 7, 0, 0, 0, 0, 0, 0], 10.0),
            histogram("roundTrip", [0, 0, 0, 0, 0, 300, 190, 10, 3, 0, 0, 4], 30.0),
            histogram("bgFusing", [0; 12], 100.0),
        ],
        events_per_second: 118.5,
        preview_drops: 2,
        refused: 3,
        errors: 1,
        superseded: 17,
        uptime_s: 3_725.0,
        cancelled: 1,
        set_aside: 0,
    }
}
