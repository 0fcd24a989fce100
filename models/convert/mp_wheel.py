"""Locate MediaPipe's face models inside the installed `mediapipe` wheel.

Uses importlib.metadata only (the heavy `mediapipe` package is never imported) and
checks each file against the wheel's RECORD hash.
"""

import base64
import hashlib
import importlib.metadata
from pathlib import Path

WHEEL_VERSION = "0.10.14"

# logical name -> path inside the wheel
MODELS = {
    "face_detection_short_range": "mediapipe/modules/face_detection/face_detection_short_range.tflite",
    "face_landmark": "mediapipe/modules/face_landmark/face_landmark.tflite",
}


def sha256_file(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def distribution():
    try:
        dist = importlib.metadata.distribution("mediapipe")
    except importlib.metadata.PackageNotFoundError as e:
        raise SystemExit(f"mediapipe=={WHEEL_VERSION} is not installed: pip install mediapipe=={WHEEL_VERSION}") from e
    if dist.version != WHEEL_VERSION:
        raise SystemExit(f"mediapipe {dist.version} is installed; these models are pinned to {WHEEL_VERSION}")
    return dist


def wheel_file(rel):
    """Absolute path of `rel` inside the installed wheel, verified against RECORD."""
    dist = distribution()
    entry = next((f for f in dist.files or [] if str(f) == rel), None)
    if entry is None:
        raise SystemExit(f"{rel} is not part of the installed mediapipe wheel")
    path = Path(dist.locate_file(entry))
    if entry.hash is not None:
        assert entry.hash.mode == "sha256"
        digest = base64.urlsafe_b64encode(hashlib.sha256(path.read_bytes()).digest()).rstrip(b"=").decode()
        if digest != entry.hash.value:
            raise SystemExit(f"{rel} does not match the wheel's RECORD hash")
    return path


def model_path(name):
    return wheel_file(MODELS[name])


def license_path():
    dist = distribution()
    rel = next(str(f) for f in dist.files if str(f).endswith(".dist-info/LICENSE"))
    return wheel_file(rel)
