#!/usr/bin/env bash
# Every test: ONNX Runtime from PyPI (once), the workspace's Rust tests, then
# the tablet page in headless Chromium against a real caricd
# (clients/web/test.sh installs Debian's chromium and the page's npm
# packages if they are missing).
set -euo pipefail
cd "$(dirname "$0")/.."
models/install-onnxruntime.sh
cargo test --release --workspace
clients/web/test.sh
