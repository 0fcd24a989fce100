#!/usr/bin/env python3
"""Regenerates the example session scripts in this folder from the face fit.

    cargo run --release -p carictl -- fit tests/fixtures/obama.jpg --json > target/fit.json
    python3 tests/scripts/make_scripts.py target/fit.json

Writes obama_widen_jaw.jsonl, obama_enlarge_nose.jsonl, obama_raise_brows.jsonl
(compact form) and obama_streamed_nose.jsonl (streamed form), and prints, for
every erase stroke, how close it comes to the points it erases (should be
<= 6 px) and to the points that stay (other curves: >= 15 px; the erased
curve's own kept points are listed separately, see README.md).

The output is formatted exactly as the Rust writer in
caric-session (daemon/session) formats it (no spaces, keys in its order,
shortest float repr), so the files also serve as byte-exact round-trip tests.
"""

import hashlib
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PHOTO_REL = "../fixtures/obama.jpg"
ERASE_COVER_PX = 6.0
KEEP_AWAY_PX = 15.0


def dumps(obj):
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def r1(v):
    return round(v, 1)


def resample(pts, step):
    """Polyline `pts` resampled at about `step` px along its length, ends kept."""
    out = [pts[0]]
    segs = list(zip(pts[:-1], pts[1:]))
    total = sum(math.dist(a, b) for a, b in segs)
    n = max(1, round(total / step))
    want = [total * k / n for k in range(1, n + 1)]
    acc, wi = 0.0, 0
    for a, b in segs:
        L = math.dist(a, b)
        while wi < len(want) and want[wi] <= acc + L + 1e-9:
            u = 0.0 if L == 0 else (want[wi] - acc) / L
            out.append([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])])
            wi += 1
        acc += L
    return out


def seg_dist(p, a, b):
    ax, ay = a
    bx, by = b
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    u = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / L2))
    return math.dist(p, (ax + u * dx, ay + u * dy))


def poly_dist(p, poly):
    if len(poly) == 1:
        return math.dist(p, poly[0])
    return min(seg_dist(p, a, b) for a, b in zip(poly[:-1], poly[1:]))


def ramp(s, width):
    """0 at s=0 and s=1, 1 in the middle, smooth ramps `width` long."""
    def smooth(u):
        u = max(0.0, min(1.0, u))
        return u * u * (3 - 2 * u)
    return min(smooth(s / width), smooth((1 - s) / width))


def arc_params(pts):
    d = [0.0]
    for a, b in zip(pts[:-1], pts[1:]):
        d.append(d[-1] + math.dist(a, b))
    return [x / d[-1] for x in d]


def idx_run(n, first, last):
    """Indices first..last inclusive on a closed curve of n points."""
    out, i = [first], first
    while i != last:
        i = (i + 1) % n
        out.append(i)
    return out


class Checker:
    def __init__(self, curves, silhouette=None):
        """`curves` of one view; the eraser's radius comes from the front
        view's `silhouette` (by default `curves`' own)."""
        self.curves = curves
        self.silhouette = silhouette or curves["silhouette"]
        self.report = []

    def erase(self, name, curve, run, stroke):
        pts = self.curves[curve]
        n = len(pts)
        run_set = set(run)
        cover = max(poly_dist(pts[i], stroke) for i in run)
        # kept points of the same curve, with their distance along the curve
        # from the nearer end of the run
        seg = [math.dist(pts[i], pts[(i + 1) % n]) for i in range(n)]

        def along(i, j):
            fwd = sum(seg[k % n] for k in range(i, i + (j - i) % n))
            return min(fwd, sum(seg) - fwd)

        own = []
        for i in range(n):
            if i in run_set:
                continue
            gap = min(along(i, run[0]), along(i, run[-1]))
            own.append((gap, poly_dist(pts[i], stroke)))
        others = min(
            poly_dist(p, stroke) for k, v in self.curves.items() if k != curve for p in v
        )
        own_next = min((d for g, d in own), default=float("inf"))
        own_far = min((d for g, d in own if g > KEEP_AWAY_PX), default=float("inf"))
        # the sketch engine's default eraser radius: 2.5 % of the silhouette's
        # longer bounding-box side (sketch::edit::SketchOptions::ERASER_FRACTION)
        sil = self.silhouette
        extent = max(max(p[k] for p in sil) - min(p[k] for p in sil) for k in (0, 1))
        radius = 0.025 * extent
        extra = sum(1 for g, d in own if d <= radius)
        line = (
            f"{name}: erases {len(run)} {curve} points, farthest {cover:.1f} px; "
            f"other curves >= {others:.1f} px; kept {curve} points >= {own_next:.1f} px, "
            f"those > {KEEP_AWAY_PX:.0f} px along the curve from the run >= {own_far:.1f} px; "
            f"a {radius:.1f} px eraser also takes {extra} neighbouring {curve} points"
        )
        self.report.append(line)
        assert cover <= ERASE_COVER_PX, line
        assert others >= KEEP_AWAY_PX, line
        assert own_far >= KEEP_AWAY_PX, line

    def draw(self, name, stroke, start_ref, end_ref):
        a = math.dist(stroke[0], start_ref)
        b = math.dist(stroke[-1], end_ref)
        line = f"{name}: starts {a:.1f} px, ends {b:.1f} px from the kept neighbours"
        self.report.append(line)
        assert a <= 20 and b <= 20, line


def compact(tool, pts, pressure=None, view="front"):
    if pressure is None:
        points = [[r1(x), r1(y)] for x, y in pts]
    else:
        points = [[r1(x), r1(y), round(p, 2)] for (x, y), p in zip(pts, pressure)]
    return {"stroke": {"tool": tool, "view": view, "points": points}}


def header_lines(sha):
    return [
        {"caricshop": "session", "version": 1},
        {"photo": {"path": PHOTO_REL, "sha256": sha}},
        {"face": 0},
    ]


def write(name, records):
    path = os.path.join(HERE, name)
    with open(path, "w") as f:
        for r in records:
            f.write(dumps(r) + "\n")
    print("wrote", path, len(records), "lines")


def rounded(stroke):
    return [[r1(x), r1(y)] for x, y in stroke]


def jaw(curves, chk):
    s = curves["silhouette"]
    n = len(s)
    cx = (s[72][0] + s[73][0]) / 2
    # image right (subject's left) side: 38..64; mirrored left side: 81..107.
    runs = [("right jaw", list(range(38, 65))), ("left jaw", list(range(81, 108)))]
    strokes = []
    for label, run in runs:
        pts = [s[i] for i in run]
        erase = rounded(resample(pts, 4.0))
        chk.erase(f"widen_jaw erase {label}", "silhouette", run, erase)
        before, after = s[(run[0] - 1) % n], s[(run[-1] + 1) % n]
        # the draw runs from the kept neighbour above to the kept one at the chin,
        # x offsets from the chin's x widened by up to 15 %.
        if label == "left jaw":
            path = [after] + pts[::-1] + [before]  # draw top-down on both sides
        else:
            path = [before] + pts + [after]
        dense = resample(path, 4.0)
        sp = arc_params(dense)
        draw = [[cx + (x - cx) * (1 + 0.15 * ramp(u, 0.3)), y] for (x, y), u in zip(dense, sp)]
        draw = rounded(draw)
        start_ref, end_ref = path[0], path[-1]
        chk.draw(f"widen_jaw draw {label}", draw, start_ref, end_ref)
        strokes.append(compact("erase", erase))
        strokes.append(compact("draw", draw))
    return strokes


def nose_strokes(curves, chk):
    """Erase the whole nose outline and redraw it as one closed stroke, 25 %
    wider about its centre line and 30 % taller below its top edge (the
    outline folds back on itself at the alae, so a partial erase there takes
    points of the kept edge too)."""
    c = curves["nose"]
    n = len(c)
    cxn = sum(p[0] for p in c) / n
    cyn = sum(p[1] for p in c) / n
    # erase: one pass round the outline, 1.5 px inside it
    inset = []
    for x, y in c:
        d = math.dist((x, y), (cxn, cyn))
        k = 1.5 / d if d > 0 else 0
        inset.append([x + (cxn - x) * k, y + (cyn - y) * k])
    erase = rounded(resample(inset + [inset[0]], 3.0))
    chk.erase("enlarge_nose erase", "nose", list(range(n)), erase)
    top_y = min(p[1] for p in c)
    grown = [[cxn + (x - cxn) * 1.25, top_y + (y - top_y) * 1.3] for x, y in c]
    draw = rounded(resample(grown + [grown[0]], 3.0))
    chk.draw("enlarge_nose draw", draw, draw[0], draw[-1])
    return erase, draw


def brows(curves, chk):
    out = []
    for name in ("right_eyebrow", "left_eyebrow"):
        c = curves[name]
        n = len(c)
        # erase: one pass round the brow, each point pulled 2.5 px toward the
        # brow's opposite edge (so the pen stays on the brow, off the eye).
        erase = []
        for i, p in enumerate(c):
            others = [q for j, q in enumerate(c) if min((i - j) % n, (j - i) % n) > 4]
            q = min(others, key=lambda q: math.dist(p, q))
            d = math.dist(p, q)
            k = min(2.5, d / 2) / d if d > 0 else 0
            erase.append([p[0] + (q[0] - p[0]) * k, p[1] + (q[1] - p[1]) * k])
        erase = rounded(resample(erase + [erase[0]], 3.0))
        chk.erase(f"raise_brows erase {name}", name, list(range(n)), erase)
        # draw: the same outline 12 px higher, closed (ends where it began).
        draw = rounded(resample([[x, y - 12.0] for x, y in c] + [[c[0][0], c[0][1] - 12.0]], 3.0))
        chk.draw(f"raise_brows draw {name}", draw, draw[0], draw[-1])
        out.append(compact("erase", erase))
        out.append(compact("draw", draw))
    return out


def streamed_nose(sha, erase, draw):
    """The enlarge-nose edit as a tablet would send it: 125 Hz samples, pressure."""
    recs = header_lines(sha)
    t = 1500.0

    def stroke(tool, pts, t0):
        recs.append({"stroke_begin": {"t": t0, "tool": tool, "view": "front"}})
        tt = t0
        for i, (x, y) in enumerate(pts):
            u = i / max(1, len(pts) - 1)
            p = round(0.35 + 0.45 * math.sin(math.pi * u) ** 0.5, 3)
            recs.append({"sample": {"t": tt, "x": x, "y": y, "p": p}})
            tt += 8.0
        tt -= 8.0
        recs.append({"stroke_end": {"t": tt + 4.0}})
        return tt + 4.0

    t = stroke("erase", erase, t)
    recs.append({"view": "side", "t": t + 900.0})
    recs.append({"view": "front", "t": t + 2400.0})
    t = stroke("draw", draw, t + 3100.0)
    recs.append({"undo": {"t": t + 700.0}})
    recs.append({"redo": {"t": t + 1300.0}})
    return recs


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    fit = json.load(open(sys.argv[1]))
    curves = fit["faces"][0]["curves"]
    photo = os.path.join(HERE, PHOTO_REL)
    sha = hashlib.sha256(open(photo, "rb").read()).hexdigest()
    chk = Checker(curves)

    write("obama_widen_jaw.jsonl", header_lines(sha) + jaw(curves, chk))
    erase, draw = nose_strokes(curves, chk)
    write("obama_enlarge_nose.jsonl", header_lines(sha) + [compact("erase", erase), compact("draw", draw)])
    write("obama_raise_brows.jsonl", header_lines(sha) + brows(curves, chk))
    write("obama_streamed_nose.jsonl", streamed_nose(sha, erase, draw))
    print("\n".join(chk.report))


if __name__ == "__main__":
    main()
