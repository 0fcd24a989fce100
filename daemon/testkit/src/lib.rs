//! What the tests and the bench binaries share, in one place (like libigl's
//! `tests/test_common.h`): a dev-dependency only, never shipped.
//!
//! * [`timing`]: medians of repeated runs, wall-clock and on-CPU;
//! * [`noise`]: deterministic pseudo-random streams for test data;
//! * [`fixtures`]: where the repository's test photos and scripts are;
//! * [`re_shading_scene`]: a synthetic portrait for reShading;
//! * `client` (feature `daemon`): a caricd in this process and a drawing
//!   stream to it, with the offline session to compare it with.

#[cfg(feature = "daemon")]
pub mod client;
pub mod fixtures;
pub mod noise;
pub mod re_shading_scene;
pub mod timing;
