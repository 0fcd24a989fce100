//! Where the repository's test data is, from any crate's tests.

use std::path::{Path, PathBuf};

/// The repository's `tests/`.
pub fn tests_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests")
}

/// `tests/fixtures/name`, a bundled photo.
pub fn fixture(name: &str) -> PathBuf {
    tests_dir().join("fixtures").join(name)
}

/// `tests/scripts/name`, a recorded session.
pub fn script(name: &str) -> PathBuf {
    tests_dir().join("scripts").join(name)
}

/// A new, empty directory under the system's temporary one, named after
/// `what`, this process and a counter.
pub fn temp_dir(what: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let dir = std::env::temp_dir().join(format!("caric-{what}-{}-{nanos}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
