//! caric-tui, caricshop's operator console: the sessions and per-stage
//! timings of a caricd, fed only by its `Monitor.Watch` stream.
//!
//! Built like tokio-console: `app` holds the state and `update`, the one
//! function that changes it; keys (`input`) and monitor messages
//! (`monitor`, a task that owns the gRPC stream and reconnects) become
//! `Action`s; `view` draws the state, a pure function of it; `console`
//! is the one loop that owns the terminal and all I/O.

pub mod app;
pub mod console;
pub mod histogram;
pub mod input;
pub mod monitor;
pub mod view;
