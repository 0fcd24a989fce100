#!/usr/bin/env bash
# The tablet page's tests: the reducer's unit tests, then the page in
# headless Chromium against a real caricd on a free loopback port.
# Installs what is missing (Debian's chromium, node_modules, ONNX Runtime); screenshots go
# to target/web-test/. Exits non-zero on any failure.
set -euo pipefail

web=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$web/../.." && pwd)
target=${CARGO_TARGET_DIR:-$root/target}
chromium=${CHROMIUM:-/usr/bin/chromium}

if [ ! -x "$chromium" ]; then
  apt-get update -qq
  apt-get install -y -qq chromium >/dev/null
fi
cd "$web"
if [ ! -d node_modules ] || [ package-lock.json -nt node_modules ]; then
  npm ci --no-audit --no-fund
fi
npm run --silent unit

cd "$root"
models/install-onnxruntime.sh
cargo build --release -p caricd
port=$(node -e 'const s = require("net").createServer().listen(0, "127.0.0.1", () => { console.log(s.address().port); s.close(); })')
journal=$(mktemp -d)
log="$target/web-test/caricd.log"
mkdir -p "$target/web-test"
grace=15
"$target/release/caricd" --listen "127.0.0.1:$port" --photo tests/fixtures/obama.jpg --journal "$journal" --detach-grace-s "$grace" >"$log" 2>&1 &
daemon=$!
trap 'kill "$daemon" 2>/dev/null || true; wait "$daemon" 2>/dev/null || true; rm -rf "$journal"' EXIT

# Ready when it serves the page over HTTP/1.1, as a browser asks for it
# (after loading its models): two minutes at most.
ready=no
for _ in $(seq 1 240); do
  kill -0 "$daemon" 2>/dev/null || { cat "$log"; echo "caricd exited before serving" >&2; exit 1; }
  if node -e 'fetch(process.argv[1]).then((r) => process.exit(r.ok ? 0 : 1), () => process.exit(1))' "http://127.0.0.1:$port/"; then
    ready=yes
    break
  fi
  sleep 0.5
done
if [ "$ready" != yes ]; then
  echo "caricd on port $port did not serve the page (GET / over HTTP/1.1) within two minutes; its log: $log" >&2
  exit 1
fi

CARICD_URL="http://127.0.0.1:$port" PHOTO=tests/fixtures/obama.jpg GROUP_PHOTO=tests/fixtures/group.jpg SHOTS="$target/web-test" CHROMIUM="$chromium" JOURNAL="$journal" GRACE_S="$grace" \
  node "$web/test/tablet.mjs" || { echo "caricd's log: $log" >&2; exit 1; }
