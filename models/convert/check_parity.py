#!/usr/bin/env python3
"""Parity of the converted ONNX face models against MediaPipe's TFLite originals.

Runs the TFLite model (ai_edge_litert interpreter, default XNNPACK CPU path) and the
ONNX model (onnxruntime CPU) on the same inputs and reports the max abs difference
per output. Inputs:

* the fixture PNGs in tests/fixtures/model_ref/ (listed in reference.json): real
  crops of the test photos plus u8 noise images; float inputs are rebuilt from the
  PNG bytes exactly as the Rust test does (float32 arithmetic):
  detector  x = u8 / 127.5 - 1   landmark  x = u8 / 255
* a few seeded float-noise tensors spanning each model's input range.

It also checks that TFLite still reproduces the outputs stored in reference.json,
and compares ONNX against TFLite's reference (non-XNNPACK) kernels as a second view.

--make-fixtures --photos DIR regenerates the PNGs and reference.json from the test
photos (obama.jpg, obama3.jpg, biden.jpg, astronaut.png; see the photos' own
PROVENANCE.md): detector inputs are each whole photo letterboxed into 128x128
(aspect kept, centred, black bars, bilinear); landmark inputs are centred squares of
1.5x the face box that the TFLite detector finds, resized to 192x192 and to 256x256
for the two landmark models (area filter), plus the astronaut's mission patch (a known false detection) as a non-face.

--timing N reports the median of N runs per model for onnxruntime and TFLite with
--threads threads (default 2).
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mp_wheel  # noqa: E402
import task_file  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FIXDIR = ROOT / "tests" / "fixtures" / "model_ref"
DET, LM, LM478 = "face_detection_short_range", "face_landmark", "face_landmarks_detector"
# The blendshape model: not an image model, checked on landmarks (blendshape_parity).
BS = "face_blendshapes"
# The Face Landmarker's 478 landmarks its blendshape model reads, in its order
# (MediaPipe's face_blendshapes_graph.cc, kLandmarksSubsetIdxs), x and y in
# pixels of the image the landmarks are in.
BS_SUBSET = (
    0, 1, 4, 5, 6, 7, 8, 10, 13, 14, 17, 21, 33, 37, 39, 40, 46, 52, 53, 54, 55, 58, 61, 63, 65, 66, 67, 70, 78, 80,
    81, 82, 84, 87, 88, 91, 93, 95, 103, 105, 107, 109, 127, 132, 133, 136, 144, 145, 146, 148, 149, 150, 152, 153,
    154, 155, 157, 158, 159, 160, 161, 162, 163, 168, 172, 173, 176, 178, 181, 185, 191, 195, 197, 234, 246, 249, 251,
    263, 267, 269, 270, 276, 282, 283, 284, 285, 288, 291, 293, 295, 296, 297, 300, 308, 310, 311, 312, 314, 317, 318,
    321, 323, 324, 332, 334, 336, 338, 356, 361, 362, 365, 373, 374, 375, 377, 378, 379, 380, 381, 382, 384, 385, 386,
    387, 388, 389, 390, 397, 398, 400, 402, 405, 409, 415, 454, 466, 468, 469, 470, 471, 472, 473, 474, 475, 476, 477)
MEDIAPIPE_REF = ROOT / "tests" / "fixtures" / "mediapipe_ref.json"
MODELS = (DET, LM, LM478)
SIZE = {DET: 128, LM: 192, LM478: 256}
# The landmark models' outputs: x, y, z per point (468 mesh vertices; the
# Face Landmarker's model adds 10 iris points) and the face-presence logit.
LANDMARKS = {LM: "conv2d_21", LM478: "Identity"}
PRESENCE = {LM: "conv2d_31", LM478: "Identity_1"}
PREFIX = {DET: "det", LM: "lm", LM478: "lm478"}
NORM_TEXT = {
    DET: "x = float32(u8) / 127.5 - 1.0  (float32 arithmetic; RGB, NHWC, row-major)",
    LM: "x = float32(u8) / 255.0  (float32 arithmetic; RGB, NHWC, row-major)",
    LM478: "x = float32(u8) / 255.0  (float32 arithmetic; RGB, NHWC, row-major)",
}
INPUT_RANGE = {DET: [-1.0, 1.0], LM: [0.0, 1.0], LM478: [0.0, 1.0]}
PHOTOS = ["obama.jpg", "obama3.jpg", "biden.jpg", "astronaut.png"]
# the astronaut's round mission patch (x0, y0, x1, y1 in astronaut.png), picked by eye; the
# short-range detector scores it only ~0.1-0.3, so this box (x1.5) is what the crop uses
PATCH_BOX = (133, 345, 213, 425)
TOP_ANCHORS = 10


def normalise(model, u8):
    x = u8.astype(np.float32)[None]
    if model == DET:
        return x / np.float32(127.5) - np.float32(1.0)
    return x / np.float32(255.0)


def f32(v):
    """Shortest decimal that round-trips the float32 value, as a Python float for json."""
    return float(np.format_float_positional(np.float32(v), unique=True, trim="-"))


def f32list(a):
    return [f32(v) for v in np.asarray(a, dtype=np.float32).ravel()]


def read_rgb(path):
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SystemExit(f"cannot read {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def write_rgb_png(path, rgb):
    assert rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3
    ok = cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    assert ok, path
    back = read_rgb(path)
    assert np.array_equal(back, rgb), f"{path} does not round-trip"


def tflite_path(model):
    """The source TFLite file of `model`: the mediapipe wheel's or the task file's."""
    return task_file.model_path(model) if model in task_file.MODELS else mp_wheel.model_path(model)


# ---------------------------------------------------------------- runtimes
class TFLite:
    def __init__(self, model, threads=2, reference_kernels=False):
        from ai_edge_litert.interpreter import Interpreter, OpResolverType

        kw = {"num_threads": threads}
        if reference_kernels:
            kw["experimental_op_resolver_type"] = OpResolverType.BUILTIN_REF
        self.it = Interpreter(model_path=str(tflite_path(model)), **kw)
        self.it.allocate_tensors()
        self.inp = self.it.get_input_details()[0]
        self.outs = self.it.get_output_details()

    def __call__(self, x):
        self.it.set_tensor(self.inp["index"], x)
        self.it.invoke()
        return {o["name"]: self.it.get_tensor(o["index"]).copy() for o in self.outs}


class Onnx:
    def __init__(self, path, threads=2):
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        self.sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
        self.inp = self.sess.get_inputs()[0].name
        self.names = [o.name for o in self.sess.get_outputs()]

    def __call__(self, x):
        return dict(zip(self.names, self.sess.run(None, {self.inp: x})))


# ---------------------------------------------------------------- detector helpers
def anchors():
    """BlazeFace short-range SSD anchors (strides 8,16,16,16; fixed size; offset 0.5)."""
    out = []
    for grid, per_cell in ((16, 2), (8, 6)):
        for y in range(grid):
            for x in range(grid):
                out += [((x + 0.5) / grid, (y + 0.5) / grid)] * per_cell
    return np.array(out, dtype=np.float64)


def detections(outs, min_score=0.5, iou_thresh=0.3):
    """Decode + greedy NMS; boxes in normalised 128x128-input coordinates."""
    reg = outs["regressors"][0].astype(np.float64)
    logit = outs["classificators"][0, :, 0].astype(np.float64)
    score = 1.0 / (1.0 + np.exp(-np.clip(logit, -100, 100)))
    a = anchors()
    cx, cy = reg[:, 0] / 128 + a[:, 0], reg[:, 1] / 128 + a[:, 1]
    w, h = reg[:, 2] / 128, reg[:, 3] / 128
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1)
    keep = []
    for i in np.argsort(-score):
        if score[i] < min_score:
            break
        b = boxes[i]
        ok = True
        for j in keep:
            c = boxes[j]
            iw = max(0, min(b[2], c[2]) - max(b[0], c[0]))
            ih = max(0, min(b[3], c[3]) - max(b[1], c[1]))
            inter = iw * ih
            union = (b[2] - b[0]) * (b[3] - b[1]) + (c[2] - c[0]) * (c[3] - c[1]) - inter
            if union > 0 and inter / union > iou_thresh:
                ok = False
                break
        if ok:
            keep.append(i)
    return [{"anchor": int(i), "score": float(score[i]), "box": boxes[i].tolist()} for i in keep]


def letterbox(rgb, size=128):
    h, w = rgb.shape[:2]
    s = size / max(h, w)
    nw, nh = max(1, round(w * s)), max(1, round(h * s))
    small = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
    out = np.zeros((size, size, 3), np.uint8)
    ox, oy = (size - nw) // 2, (size - nh) // 2
    out[oy:oy + nh, ox:ox + nw] = small
    return out, {"resized_w": nw, "resized_h": nh, "offset_x": ox, "offset_y": oy}


def box_to_photo(box, lb, photo_shape, size=128):
    """Normalised letterbox-input box -> photo pixel box."""
    h, w = photo_shape[:2]
    sx, sy = lb["resized_w"] / w, lb["resized_h"] / h
    x0 = (box[0] * size - lb["offset_x"]) / sx
    x1 = (box[2] * size - lb["offset_x"]) / sx
    y0 = (box[1] * size - lb["offset_y"]) / sy
    y1 = (box[3] * size - lb["offset_y"]) / sy
    return [x0, y0, x1, y1]


def square_crop(rgb, box, scale, size):
    """Centred square of scale*max(w,h) around box, zero-padded outside, resized to size."""
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    side = max(1, round(scale * max(box[2] - box[0], box[3] - box[1])))
    x0, y0 = round(cx - side / 2), round(cy - side / 2)
    h, w = rgb.shape[:2]
    canvas = np.zeros((side, side, 3), np.uint8)
    sx0, sy0, sx1, sy1 = max(0, x0), max(0, y0), min(w, x0 + side), min(h, y0 + side)
    if sx1 > sx0 and sy1 > sy0:
        canvas[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = rgb[sy0:sy1, sx0:sx1]
    interp = cv2.INTER_AREA if side > size else cv2.INTER_LINEAR
    return cv2.resize(canvas, (size, size), interpolation=interp), [x0, y0, side]


# ---------------------------------------------------------------- fixtures
def make_fixtures(photos_dir):
    photos_dir = Path(photos_dir)
    FIXDIR.mkdir(parents=True, exist_ok=True)
    runtimes = {m: TFLite(m) for m in MODELS}
    entries = []
    log = []

    def add(name, model, rgb, source):
        path = FIXDIR / f"{name}.png"
        write_rgb_png(path, rgb)
        u8 = read_rgb(path)
        outs = runtimes[model](normalise(model, u8))
        e = {"png": path.name, "model": model, "width": SIZE[model], "height": SIZE[model],
             "normalisation": NORM_TEXT[model], "source": source}
        if model == DET:
            logit = outs["classificators"][0, :, 0]
            top = np.argsort(-logit, kind="stable")[:TOP_ANCHORS]
            e["tflite"] = {
                "classificators": f32list(logit),
                "regressors_top": [{"anchor": int(i), "regressors": f32list(outs["regressors"][0, i])}
                                   for i in top],
            }
        else:
            e["tflite"] = {"landmarks": f32list(outs[LANDMARKS[model]]),
                           "presence_logit": f32(outs[PRESENCE[model]].ravel()[0])}
        entries.append(e)
        return outs

    for photo in PHOTOS:
        rgb = read_rgb(photos_dir / photo)
        stem = Path(photo).stem
        lb_img, lb = letterbox(rgb, SIZE[DET])
        outs = add(f"det_{stem}", DET, lb_img,
                   {"photo": photo, "op": "letterbox: aspect kept, centred, black bars, bilinear (cv2.INTER_LINEAR)",
                    **lb})
        dets = detections(outs)
        log.append(f"{photo}: {len(dets)} detection(s) " +
                   ", ".join(f"score {d['score']:.3f} box {[round(v, 3) for v in d['box']]}" for d in dets))
        if not dets:
            raise SystemExit(f"no face found in {photo}")
        face = dets[0]
        fbox = box_to_photo(face["box"], lb, rgb.shape)
        for model in (LM, LM478):
            crop, (x0, y0, side) = square_crop(rgb, fbox, 1.5, SIZE[model])
            add(f"{PREFIX[model]}_{stem}", model, crop,
                {"photo": photo, "op": "centred square of 1.5x the TFLite detector's best face box, "
                                       "zero-padded, resized (cv2.INTER_AREA)",
                 "crop_x": x0, "crop_y": y0, "crop_side": side, "detector_score": round(face["score"], 4)})
        if photo == "astronaut.png":
            # the mission patch: the detector's second, non-face hit if it has one near PATCH_BOX
            px, py = (PATCH_BOX[0] + PATCH_BOX[2]) / 2, (PATCH_BOX[1] + PATCH_BOX[3]) / 2
            patch = None
            for d in dets[1:]:
                b = box_to_photo(d["box"], lb, rgb.shape)
                if b[0] <= px <= b[2] and b[1] <= py <= b[3]:
                    patch = (d, b)
                    break
            if patch:
                pbox = patch[1]
                how = (f"centred square of 1.5x the detector's false-positive box on the mission patch "
                       f"(score {patch[0]['score']:.3f})")
            else:
                pbox = list(PATCH_BOX)
                how = f"centred square of 1.5x a hand-picked box {list(PATCH_BOX)} around the mission patch"
            for model in (LM, LM478):
                crop, (x0, y0, side) = square_crop(rgb, pbox, 1.5, SIZE[model])
                log.append(f"astronaut patch crop ({model}): {how}, x {x0} y {y0} side {side}")
                add(f"{PREFIX[model]}_astronaut_patch", model, crop,
                    {"photo": photo, "op": how + ", zero-padded, resized (cv2.INTER_AREA)",
                     "crop_x": x0, "crop_y": y0, "crop_side": side, "non_face": True})

    for model, offset in ((DET, 0), (LM, 10), (LM478, 20)):
        for seed in (0, 1):
            rng = np.random.default_rng(1000 + seed + offset)
            img = rng.integers(0, 256, size=(SIZE[model], SIZE[model], 3), dtype=np.uint8)
            add(f"{PREFIX[model]}_noise_u8_{seed}", model, img,
                {"op": f"uniform u8 noise, numpy default_rng({1000 + seed + offset})"
                       ".integers(0, 256, (H, W, 3), uint8)"})

    ref = {
        "about": "TFLite reference outputs of MediaPipe's face models (the detector from the mediapipe==%s wheel, "
                 "the landmark model from the Face Landmarker task in %s==%s) on these PNGs; regenerate with "
                 "models/convert/check_parity.py --make-fixtures." % (mp_wheel.WHEEL_VERSION, task_file.PACKAGE, task_file.VERSION),
        "models": {
            DET: {"onnx": "models/face_detection_short_range.onnx", "input": "input [1,128,128,3] float32 NHWC",
                  "outputs": "regressors [1,896,16], classificators [1,896,1] (logits)",
                  "stored": f"classificators: all 896 logits; regressors: the {TOP_ANCHORS} rows with the "
                            "highest logit, as {anchor, 16 floats}, highest first",
                  "tolerance_hint": "compare relatively, |ref - got| <= 1e-3 * max(1, |ref|): raw logits and "
                                    "regressors reach ~1e4 in the black letterbox bars, where float32 "
                                    "rounding alone gives absolute differences ~1e-2"},
            LM: {"onnx": "models/face_landmark.onnx", "input": "input_1 [1,192,192,3] float32 NHWC",
                 "outputs": "conv2d_21 [1,1,1,1404] (468 x,y,z in input pixels), conv2d_31 [1,1,1,1] "
                            "(face presence logit)",
                 "stored": "landmarks: all 1404 floats; presence_logit",
                 "tolerance_hint": "absolute 1e-3 on landmarks (values up to ~200) and on the logit"},
            LM478: {"onnx": "models/face_landmarks_detector.onnx", "input": "input_12 [1,256,256,3] float32 NHWC",
                 "outputs": "Identity [1,1,1,1434] (478 x,y,z in input pixels: 468 mesh vertices, 10 iris "
                            "points), Identity_1 [1,1,1,1] (face presence logit)",
                 "stored": "landmarks: all 1434 floats; presence_logit",
                 "tolerance_hint": "absolute 1e-3 on landmarks (values up to ~260) and on the logit"},
        },
        "tflite_runtime": "ai_edge_litert Interpreter, default CPU (XNNPACK) path, float32",
        "entries": entries,
    }
    (FIXDIR / "reference.json").write_text(json.dumps(ref, indent=1) + "\n")
    return log


# ---------------------------------------------------------------- parity
def parity_inputs(ref):
    """[(label, model, float input)] from the fixture PNGs plus seeded float noise."""
    items = []
    for e in ref["entries"]:
        u8 = read_rgb(FIXDIR / e["png"])
        assert u8.shape == (e["height"], e["width"], 3)
        items.append((e["png"], e["model"], normalise(e["model"], u8)))
    for model in MODELS:
        lo, hi = INPUT_RANGE[model]
        for seed in (0, 1):
            x = np.random.default_rng(seed).uniform(lo, hi, (1, SIZE[model], SIZE[model], 3)).astype(np.float32)
            items.append((f"float_noise_{seed}", model, x))
    return items


def check_reference(entry, outs):
    """Max abs difference between TFLite now and the stored reference."""
    t = entry["tflite"]
    if entry["model"] == DET:
        d = np.abs(np.array(t["classificators"], np.float32) - outs["classificators"][0, :, 0]).max()
        for r in t["regressors_top"]:
            d = max(d, np.abs(np.array(r["regressors"], np.float32) - outs["regressors"][0, r["anchor"]]).max())
    else:
        m = entry["model"]
        d = np.abs(np.array(t["landmarks"], np.float32) - outs[LANDMARKS[m]].ravel()).max()
        d = max(d, abs(np.float32(t["presence_logit"]) - outs[PRESENCE[m]].ravel()[0]))
    return float(d)


def blendshape_parity(onnx_dir, threads, verbose):
    """The blendshape model against TFLite on MediaPipe's own Face Landmarker
    landmarks of the fixture photos (tests/fixtures/mediapipe_ref.json) and 2
    seeded float-noise point sets; and, fed those landmarks, against the
    scores MediaPipe's FaceLandmarker reported for them (its own pipeline end
    to end, which checks how the model is fed)."""
    ref = json.loads(MEDIAPIPE_REF.read_text())
    items = []
    for photo, entry in ref["photos"].items():
        for k, face in enumerate(entry["landmarker_faces"]):
            pts = np.array([face["landmarks"][i][:2] for i in BS_SUBSET], np.float32)[None]
            items.append((f"{photo}#{k}", pts, face["blendshapes"]))
    for seed in (0, 1):
        pts = np.random.default_rng(seed).uniform(0, 1000, (1, len(BS_SUBSET), 2)).astype(np.float32)
        items.append((f"float_noise_{seed}", pts, None))
    tfl, tref = TFLite(BS, threads), TFLite(BS, threads, reference_kernels=True)
    onx = Onnx(Path(onnx_dir) / f"{BS}.onnx", threads)
    r = {"inputs": [], "max_abs_diff": {}, "max_rel_diff": {}, "max_abs_diff_vs_tflite_reference_kernels": {},
         "output_range": {}, "mediapipe_end_to_end_max_abs_diff": 0.0}
    for label, x, scores in items:
        a, b, c = tfl(x), tref(x), onx(x)
        r["inputs"].append(label)
        for k in a:
            d = float(np.abs(a[k] - c[k]).max())
            r["max_abs_diff"][k] = max(r["max_abs_diff"].get(k, 0.0), d)
            r["max_rel_diff"][k] = max(r["max_rel_diff"].get(k, 0.0),
                                       float((np.abs(a[k] - c[k]) / np.maximum(np.abs(a[k]), 1.0)).max()))
            r["max_abs_diff_vs_tflite_reference_kernels"][k] = max(
                r["max_abs_diff_vs_tflite_reference_kernels"].get(k, 0.0), float(np.abs(b[k] - c[k]).max()))
            lo, hi = r["output_range"].get(k, (np.inf, -np.inf))
            r["output_range"][k] = (min(lo, float(a[k].min())), max(hi, float(a[k].max())))
        extra = ""
        if scores is not None:
            (out,) = c.values()
            mp_scores = np.array(list(scores.values()), np.float32)
            e2e = float(np.abs(out - mp_scores).max())
            r["mediapipe_end_to_end_max_abs_diff"] = max(r["mediapipe_end_to_end_max_abs_diff"], e2e)
            extra = f"vs MediaPipe's FaceLandmarker {e2e:.3g}"
        if verbose:
            print(f"{BS:28s} {label:26s} " + " ".join(f"{k} {float(np.abs(a[k] - c[k]).max()):.3g}" for k in a)
                  + "  " + extra)
    return r


def run_parity(onnx_dir=ROOT / "models", threads=2, timing=0, verbose=True):
    ref = json.loads((FIXDIR / "reference.json").read_text())
    by_png = {e["png"]: e for e in ref["entries"]}
    rt = {m: (TFLite(m, threads), TFLite(m, threads, reference_kernels=True), Onnx(Path(onnx_dir) / f"{m}.onnx", threads))
          for m in MODELS}
    res = {m: {"inputs": [], "max_abs_diff": {}, "max_rel_diff": {},
               "max_abs_diff_vs_tflite_reference_kernels": {}, "output_range": {}} for m in MODELS}
    res[DET]["det_max_abs_diff_as_used"] = {}
    presence = {LM: {}, LM478: {}}
    ref_drift = 0.0
    rows = []
    for label, model, x in parity_inputs(ref):
        tfl, tref, onx = rt[model]
        a, b, c = tfl(x), tref(x), onx(x)
        r = res[model]
        r["inputs"].append(label)
        diffs = {}
        for k in a:
            assert a[k].shape == c[k].shape, (k, a[k].shape, c[k].shape)
            d = float(np.abs(a[k] - c[k]).max())
            diffs[k] = d
            r["max_abs_diff"][k] = max(r["max_abs_diff"].get(k, 0.0), d)
            r["max_abs_diff_vs_tflite_reference_kernels"][k] = max(
                r["max_abs_diff_vs_tflite_reference_kernels"].get(k, 0.0), float(np.abs(b[k] - c[k]).max()))
            rel = float((np.abs(a[k] - c[k]) / np.maximum(np.abs(a[k]), 1.0)).max())
            r["max_rel_diff"][k] = max(r["max_rel_diff"].get(k, 0.0), rel)
            lo, hi = r["output_range"].get(k, (np.inf, -np.inf))
            r["output_range"][k] = (min(lo, float(a[k].min())), max(hi, float(a[k].max())))
        extra = ""
        if model == DET:
            # what MediaPipe consumes: logits clipped to +-100 -> sigmoid; boxes of anchors that fire
            ca, cc = (np.clip(v["classificators"], -100, 100) for v in (a, c))
            sa, sc = 1 / (1 + np.exp(-ca.astype(np.float64))), 1 / (1 + np.exp(-cc.astype(np.float64)))
            fired = ca[0, :, 0] >= 0
            upd = {"classificators_clipped_100": float(np.abs(ca - cc).max()),
                   "score_sigmoid": float(np.abs(sa - sc).max()),
                   "regressors_of_anchors_with_score>=0.5":
                       float(np.abs(a["regressors"][0, fired] - c["regressors"][0, fired]).max()) if fired.any() else 0.0}
            for k2, v2 in upd.items():
                r["det_max_abs_diff_as_used"][k2] = max(r["det_max_abs_diff_as_used"].get(k2, 0.0), v2)
        if model in PRESENCE:
            k = PRESENCE[model]
            presence[model][label] = [f32(a[k].ravel()[0]), f32(c[k].ravel()[0])]
            extra = f"presence logit tflite {float(a[k].ravel()[0]):+.4f} onnx {float(c[k].ravel()[0]):+.4f}"
        else:
            dets = detections(a)
            extra = f"best score {max([d['score'] for d in dets], default=0):.4f}, {len(dets)} det(s) >= 0.5"
        if label in by_png:
            drift = check_reference(by_png[label], a)
            ref_drift = max(ref_drift, drift)
            extra += f", stored-reference drift {drift:.2g}"
        rows.append((model, label, diffs, extra))
        if verbose:
            print(f"{model:28s} {label:26s} " + " ".join(f"{k} {v:.3g}" for k, v in diffs.items()) + "  " + extra)
    for m in presence:
        res[m]["presence_logit_tflite_onnx"] = presence[m]
    res[BS] = blendshape_parity(onnx_dir, threads, verbose)
    for m in res:
        res[m]["output_range"] = {k: [f32(lo), f32(hi)] for k, (lo, hi) in res[m]["output_range"].items()}
    if timing:
        for m in MODELS:
            x = np.random.default_rng(7).uniform(*INPUT_RANGE[m], (1, SIZE[m], SIZE[m], 3)).astype(np.float32)
            t = {}
            for name, f in (("onnxruntime", rt[m][2]), ("tflite_xnnpack", rt[m][0])):
                for _ in range(10):
                    f(x)
                ts = []
                for _ in range(timing):
                    t0 = time.perf_counter()
                    f(x)
                    ts.append(time.perf_counter() - t0)
                t[name] = round(statistics.median(ts) * 1e3, 3)
            res[m]["median_ms"] = {"threads": threads, "runs": timing, **t}
            if verbose:
                print(f"timing {m}: median of {timing} runs, {threads} threads: " +
                      ", ".join(f"{k} {v} ms" for k, v in t.items()))
    if verbose:
        for m in res:
            print(f"{m}: over {len(res[m]['inputs'])} inputs, max abs diff vs TFLite {res[m]['max_abs_diff']}; "
                  f"max rel diff {res[m]['max_rel_diff']}; "
                  f"vs TFLite reference kernels {res[m]['max_abs_diff_vs_tflite_reference_kernels']}")
        print(f"{DET} as MediaPipe uses it: {res[DET]['det_max_abs_diff_as_used']}")
        print(f"stored reference.json vs TFLite now: max abs diff {ref_drift:.3g}")
    return res, ref_drift


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--make-fixtures", action="store_true", help="regenerate tests/fixtures/model_ref/")
    ap.add_argument("--photos", help="folder with obama.jpg, obama3.jpg, biden.jpg, astronaut.png")
    ap.add_argument("--onnx-dir", default=str(ROOT / "models"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--timing", type=int, default=0, metavar="N", help="median of N timed runs per model")
    ap.add_argument("--tolerance", type=float, default=1e-3,
                    help="fail when any |tflite - onnx| / max(|tflite|, 1) exceeds this")
    a = ap.parse_args(argv)
    if a.make_fixtures:
        if not a.photos:
            ap.error("--make-fixtures needs --photos DIR")
        for line in make_fixtures(a.photos):
            print(line)
    res, drift = run_parity(a.onnx_dir, a.threads, a.timing)
    worst = max(v for m in res.values() for v in m["max_rel_diff"].values())
    if worst > a.tolerance or drift > 0:
        print(f"FAIL: worst relative diff {worst:.3g} (tolerance {a.tolerance}), reference drift {drift:.3g}")
        return 1
    print(f"OK: worst relative diff {worst:.3g} <= {a.tolerance}; reference.json reproduced exactly")
    return 0


if __name__ == "__main__":
    sys.exit(main())
