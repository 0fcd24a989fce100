#!/usr/bin/env python3
"""Regenerates docs/gallery.jpg: every fixture portrait under its strong and
extreme edit (tests/scripts/<photo>_{strong,extreme}.jsonl), one row each:
the photo | ours | 2D-Warping | 3D-Warping, cropped about the face.

    python3 -m venv target/gallery-venv && target/gallery-venv/bin/pip install pillow
    cargo build --release -p carictl
    target/gallery-venv/bin/python docs/make_gallery.py

Runs `carictl fit --json` and `carictl edit --compare DIR` (into
target/gallery/), then tiles the pictures. Full-size pictures stay in
target/gallery/<photo>_<edit>/ for looking at closely.
"""

import json
import os
import subprocess
import sys

from PIL import Image, ImageDraw

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PHOTOS = ["obama.jpg", "obama3.jpg", "biden.jpg", "astronaut.png", "obama_tilted.jpg"]
EDITS = ["strong", "extreme"]
TILE = 300
COLUMNS = [("input.png", "photo"), ("ours.png", "ours"), ("2d_warping.png", "2D-Warping"), ("3d_warping.png", "3D-Warping")]


def carictl(*args, capture=False):
    exe = os.path.join(ROOT, "target", "release", "carictl")
    return subprocess.run([exe, *args], check=True, capture_output=capture, text=True, cwd=ROOT)


def main():
    out_root = os.path.join(ROOT, "target", "gallery")
    rows = []
    for photo in PHOTOS:
        path = os.path.join("tests", "fixtures", photo)
        fit = json.loads(carictl("fit", path, "--json", capture=True).stdout)
        x0, y0, x1, y1 = fit["faces"][0]["box"]
        cx, cy, side = (x0 + x1) / 2, (y0 + y1) / 2, 1.9 * max(x1 - x0, y1 - y0)
        crop = (int(cx - side / 2), int(cy - side / 2), int(cx + side / 2), int(cy + side / 2))
        for edit in EDITS:
            stem = f"{os.path.splitext(photo)[0]}_{edit}"
            d = os.path.join(out_root, stem)
            os.makedirs(d, exist_ok=True)
            carictl("edit", path, "--script", f"tests/scripts/{stem}.jsonl", "--compare", d, "--stages", os.path.join(d, "stages"))
            rows.append((stem, [Image.open(os.path.join(d, f)).convert("RGB").crop(crop).resize((TILE, TILE)) for f, _ in COLUMNS]))
    head = 24
    sheet = Image.new("RGB", (TILE * len(COLUMNS), head + (TILE + head) * len(rows)), "white")
    draw = ImageDraw.Draw(sheet)
    for k, (_, label) in enumerate(COLUMNS):
        draw.text((k * TILE + 6, 6), label, fill="black")
    for r, (stem, tiles) in enumerate(rows):
        y = head + r * (TILE + head)
        draw.text((6, y + 6), stem, fill="black")
        for k, tile in enumerate(tiles):
            sheet.paste(tile, (k * TILE, y + head))
    target = os.path.join(ROOT, "docs", "gallery.jpg")
    sheet.save(target, quality=88)
    print("wrote", target, sheet.size)


if __name__ == "__main__":
    sys.exit(main())
