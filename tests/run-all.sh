#!/usr/bin/env bash
# Every test: ONNX Runtime from PyPI (once), the lint gate, the workspace's
# Rust tests, then the tablet page in headless Chromium against a real caricd
# (clients/web/test.sh installs Debian's chromium and the page's npm packages
# if they are missing).
set -euo pipefail
cd "$(dirname "$0")/.."
# What the tests write to the system's temporary directory (journals,
# certificates, pictures, the browser's profile) goes to one of their own,
# removed when they end, pass or fail.
TMPDIR=$(mktemp -d -t caric-tests.XXXXXX)
export TMPDIR
trap 'rm -rf "$TMPDIR"' EXIT
models/install-onnxruntime.sh
# The lint gate first: formatting (rustfmt.toml) and every clippy warning.
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
cargo test --release --workspace
# carictl's library is a client of the daemon alone: it builds without the
# pipeline, and nothing it pulls in is ONNX Runtime or faer.
cargo build --release -p carictl --lib --no-default-features
if cargo tree -p carictl --no-default-features -e normal --prefix none | grep -E '^(ort|faer) '; then
    echo "carictl's library (no default features) depends on ort or faer" >&2
    exit 1
fi
clients/web/test.sh
