#!/usr/bin/env bash
# Installs the ONNX Runtime shared library that `ort` (load-dynamic) opens, from
# the PyPI `onnxruntime` wheel, into the repo's git-ignored `.ort/`. Idempotent:
# does nothing when the library is already there.
set -euo pipefail
version=1.32.0
lib=libonnxruntime.so.$version
root=$(cd "$(dirname "$0")/.." && pwd)
dest=$root/.ort
if [ -f "$dest/$lib" ]; then
  exit 0
fi
mkdir -p "$dest/wheel"
python3 -m pip download --quiet --disable-pip-version-check --no-deps \
  --only-binary=:all: "onnxruntime==$version" -d "$dest/wheel"
wheel=$(ls "$dest"/wheel/onnxruntime-"$version"-*.whl | head -n 1)
python3 - "$wheel" "$dest" "$lib" <<'PY'
import sys, zipfile, hashlib, pathlib
wheel, dest, lib = sys.argv[1:]
with zipfile.ZipFile(wheel) as z:
    data = z.read(f"onnxruntime/capi/{lib}")
    licence = z.read("onnxruntime/LICENSE")
out = pathlib.Path(dest) / lib
tmp = out.with_suffix(".part")
tmp.write_bytes(data)
tmp.rename(out)
(pathlib.Path(dest) / "LICENSE-onnxruntime").write_bytes(licence)
print(f"installed {out.name} ({len(data)} bytes, sha256 {hashlib.sha256(data).hexdigest()}) into .ort/")
PY
rm -rf "$dest/wheel"
