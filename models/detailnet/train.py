#!/usr/bin/env python3
"""Train detailNet (paper §5): a blurry rendered patch P_b -> its high-frequency residual.

    python3 models/detailnet/train.py --data DIR --out OUT \
        [--target residual|direct] [--steps N] [--minutes M] [--seed S]

DIR comes from `caric-datagen detailnet ...` (models/detailnet/DATA.md): blurry.npy,
sharp.npy (N,3,128,128), mask.npy (N,1,128,128), float16, samples.jsonl (one line per
patch, with its source photo and split), and heldout/ (whole held-out faces).

- Held-out split by source photo, made by the generator (biden.jpg and astronaut.png,
  caricNet's held-out people): the test patches and the whole held-out faces.
- Architecture: a small pix2pix generator (3-level U-Net, base width 16, 0.2 M
  parameters, nearest upsampling) and a PatchGAN discriminator on (P_b, P_s); loss
  L1 (weight 100) + conditional GAN (Eq. 1-2), both over the face mask.
  `--target residual` (the paper's detailNet): the generator's output is added to
  P_b, so it learns P_s - P_b; `--target direct` (the ablation): it is P_s itself.
- Fixed seeds; a checkpoint every `--eval-every` steps (`--out`/checkpoint.pt),
  resumed automatically; stops at `--steps` or after `--minutes` of training.
  Every evaluation is kept in the history, so two runs compare at equal steps.
- Exports `--out`/detailnet.onnx: input `patch` 1x3x128x128, output `residual`
  1x3x128x128, both RGB 0-255 (the direct model exports its prediction minus the
  input, so serving is the same for both), and writes `--out`/metrics.json: held-out
  MSE in 0-255 units (per colour sample inside the mask) of the model and of doing
  nothing (P_b), and the seam measure on whole held-out faces tiled as in serving.
CPU only; torch from PyPI.
"""

import argparse
import json
import os
import sys
import time

import numpy as np
import torch
import torch.nn as nn

# Run as a script: models/ holds the pix2pix pieces caricNet shares.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from pix2pix import PatchGAN, UNet, autocast, gan_step, load_checkpoint, optimizers, save_checkpoint  # noqa: E402

PATCH = 128
# Serving's tiling (daemon/stages/src/detail_enhance.rs): 128² patches, 32 px of
# overlap, linear ramps across the overlap.
OVERLAP = 32


class Generator(UNet):
    """3-level U-Net on x in [-1, 1]; returns the sharp patch in [-1, 1] units."""

    def __init__(self, target="residual", base=16):
        super().__init__()
        self.target = target
        self.build_unet(3, 3, base)
        if target == "residual":
            # Start from "no detail": the identity.
            nn.init.zeros_(self.out.weight)
            nn.init.zeros_(self.out.bias)

    def forward(self, x):
        y = self.unet(x)
        return x + y if self.target == "residual" else y


class Exported(nn.Module):
    """What serving runs: 0-255 patch in, 0-255 residual out."""

    def __init__(self, gen):
        super().__init__()
        self.gen = gen

    def forward(self, patch):
        sharp = (self.gen(patch / 127.5 - 1.0) + 1.0) * 127.5
        return sharp - patch


def load(data):
    # In memory as float16: random batches from a memory map were slower than a step.
    arrays = {k: np.load(os.path.join(data, f"{k}.npy")) for k in ("blurry", "sharp", "mask")}
    with open(os.path.join(data, "samples.jsonl")) as f:
        samples = [json.loads(line) for line in f if line.strip()]
    train = np.array([i for i, s in enumerate(samples) if s["split"] == "train"])
    test = np.array([i for i, s in enumerate(samples) if s["split"] == "test"])
    return arrays, train, test


def load_faces(data):
    """The whole held-out faces: (blurry, sharp, mask) as H×W×3 / H×W float32 arrays."""
    d = os.path.join(data, "heldout")
    with open(os.path.join(d, "faces.jsonl")) as f:
        faces = [json.loads(line) for line in f if line.strip()]
    out = []
    for face in faces:
        arr = {k: np.load(os.path.join(d, face[k])).astype(np.float32) for k in ("blurry", "sharp", "mask")}
        out.append((arr["blurry"].transpose(1, 2, 0), arr["sharp"].transpose(1, 2, 0), arr["mask"][0] > 0.5))
    return out


def batch(arrays, idx, rng=None):
    x, y, m = (torch.from_numpy(arrays[k][idx].astype(np.float32)) for k in ("blurry", "sharp", "mask"))
    if rng is not None and rng.random() < 0.5:  # a face's mirror image is a face
        x, y, m = x.flip(3), y.flip(3), m.flip(3)
    cl = lambda t: t.contiguous(memory_format=torch.channels_last)
    return cl(x / 127.5 - 1.0), cl(y / 127.5 - 1.0), cl(m)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--target", default="residual", choices=["residual", "direct"])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--lr", type=float, default=2e-4)
    ap.add_argument("--l1-weight", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--base", type=int, default=16, help="channels of the U-Net's first level")
    ap.add_argument("--eval-every", type=int, default=250)
    ap.add_argument("--fp32", action="store_true",
                    help="no bfloat16 autocast (2-3x slower on this machine's CPU)")
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    arrays, train, test = load(args.data)
    faces = load_faces(args.data)
    gen = Generator(args.target, args.base).to(memory_format=torch.channels_last)
    # 16x16 verdicts on a 128² patch.
    disc = PatchGAN(6).to(memory_format=torch.channels_last)
    opt_g, opt_d = optimizers(gen, disc, args.lr)
    ckpt = os.path.join(args.out, "checkpoint.pt")
    history, step, spent = [], 0, 0.0
    state = load_checkpoint(ckpt, gen, disc, opt_g, opt_d)
    if state is not None:
        history, step, spent = state["history"], state["step"], state["seconds"]
        print(f"resumed after step {step} ({spent / 60:.1f} min)")
    params = sum(p.numel() for p in gen.parameters())
    print(f"{len(train)} training / {len(test)} held-out patches, {len(faces)} held-out faces; "
          f"generator {params / 1e6:.3f} M parameters, target {args.target}")
    sums = {"l1": 0.0, "gan": 0.0, "d": 0.0}
    since, t0 = 0, time.time()
    while step < args.steps and spent + (time.time() - t0) < args.minutes * 60:
        # Each step's batch follows from the seed and the step: resuming replays nothing.
        rng = np.random.default_rng([args.seed, step])
        x, y, m = batch(arrays, np.sort(rng.choice(train, args.batch, replace=False)), rng)
        gen.train(); disc.train()
        with autocast(not args.fp32):
            fake = gen(x).float()
        loss_l1 = (torch.abs(fake - y) * m).sum() / (3 * m.sum()).clamp(min=1)
        losses = gan_step(disc, opt_g, opt_d, x, y, fake, loss_l1, args.l1_weight, not args.fp32)
        sums = {k: v + losses[k] for k, v in sums.items()}
        step += 1; since += 1
        if step % args.eval_every == 0 or step == args.steps:
            seconds = time.time() - t0
            spent += seconds
            entry = {"step": step, "minutes": round(spent / 60, 2), "samples_per_s": round(since * args.batch / seconds, 1),
                     **{k: v / since for k, v in sums.items()},
                     # every 4th held-out patch during training, all of them at the end
                     "test_mse_quarter": evaluate(gen, arrays, test[::4])}
            history.append(entry)
            print(json.dumps(entry), flush=True)
            save_checkpoint(ckpt, gen, disc, opt_g, opt_d, history=history, step=step, seconds=spent)
            sums = {k: 0.0 for k in sums}
            since, t0 = 0, time.time()
    spent += time.time() - t0
    gen = gen.float().to(memory_format=torch.contiguous_format).eval()
    export(gen, args.out)
    seams = {name: seam_report(net, faces) for name, net in [("model", gen), ("input", None)]}
    with open(os.path.join(args.out, "metrics.json"), "w") as f:
        json.dump({"target": args.target, "train_patches": int(len(train)), "test_patches": int(len(test)),
                   "held_out_faces": len(faces), "generator_parameters": params, "steps": step,
                   "batch": args.batch, "minutes": spent / 60, "base": args.base, "bf16": not args.fp32,
                   "seed": args.seed, "history": history, "test_mse": evaluate(gen, arrays, test),
                   "test_mse_input": evaluate(None, arrays, test),
                   "mse_units": "0-255 intensity squared, per colour sample inside the face mask",
                   "seams": seams}, f, indent=1)


@torch.no_grad()
def evaluate(gen, arrays, test, chunk=64):
    """Held-out MSE against P_s in 0-255 units inside the mask (gen None: P_b itself)."""
    if gen is not None:
        gen.eval()
    err, count = 0.0, 0.0
    for k in range(0, len(test), chunk):
        x, y, m = batch(arrays, test[k:k + chunk])
        pred = x if gen is None else gen(x).float().clamp(-1, 1)
        err += float((((pred - y) * 127.5) ** 2 * m).sum())
        count += 3 * float(m.sum())
    return err / max(count, 1.0)


def ramp(n):
    """Serving's blending weight along one axis of a patch: rising over the overlap."""
    t = np.arange(n) + 0.5
    return np.clip(np.minimum(t, n - t) / OVERLAP, 1.0 / OVERLAP, 1.0)


def starts(lo, hi, size, stride):
    """Patch origins covering [lo, hi): stride apart, the last one flush with hi."""
    if hi - lo <= size:
        return [lo]
    s = list(range(lo, hi - size, stride))
    return s + [hi - size]


def tiles(mask, stride):
    """Patch origins (rows, columns) over the mask's bounding box, grown to a patch
    where it is smaller and kept inside the image where the image allows."""
    out = []
    for axis, n in enumerate(mask.shape):
        idx = np.nonzero(mask.any(axis=1 - axis))[0]
        lo = max(0, min(int(idx.min()), n - PATCH))
        hi = max(int(idx.max()) + 1, lo + PATCH)
        out.append(starts(lo, hi, PATCH, stride))
    return out


@torch.no_grad()
def enhance(gen, img, mask, stride, blend):
    """The face tiled into 128² patches `stride` apart, each residual added (weighted
    by ramps where blend, else later patches overwrite: hard borders), the outside of
    the mask unchanged. img H×W×3 (0-255), mask H×W bool (padded to a patch if smaller)."""
    h, w = mask.shape
    pad = np.zeros((max(h, PATCH), max(w, PATCH), 3), np.float32)
    pad[:h, :w] = img
    acc = np.zeros_like(pad)
    wsum = np.zeros(pad.shape[:2], np.float32)
    win = np.outer(ramp(PATCH), ramp(PATCH)) if blend else np.ones((PATCH, PATCH), np.float32)
    rows, cols = tiles(mask, stride)
    for y in rows:
        for x in cols:
            p = pad[y:y + PATCH, x:x + PATCH]
            inp = torch.from_numpy(p.transpose(2, 0, 1)[None].copy())
            r = Exported(gen)(inp)[0].numpy().transpose(1, 2, 0) if gen is not None else np.zeros_like(p)
            if blend:
                acc[y:y + PATCH, x:x + PATCH] += r * win[..., None]
                wsum[y:y + PATCH, x:x + PATCH] += win
            else:
                acc[y:y + PATCH, x:x + PATCH] = r
                wsum[y:y + PATCH, x:x + PATCH] = 1.0
    res = acc[:h, :w] / np.maximum(wsum[:h, :w], 1e-6)[..., None]
    return np.where(mask[..., None], np.clip(img + res, 0, 255), img)


def seam_jump(img, mask, x_borders, y_borders):
    """Mean |intensity jump| between neighbour pixels across the given patch borders,
    minus that between neighbours elsewhere, both inside the mask (grey = mean RGB)."""
    g = img.mean(axis=2)
    dx, mx = np.abs(g[:, 1:] - g[:, :-1]), mask[:, 1:] & mask[:, :-1]
    dy, my = np.abs(g[1:] - g[:-1]), mask[1:] & mask[:-1]
    bx = np.zeros_like(mx); bx[:, [b - 1 for b in x_borders if 0 < b < g.shape[1]]] = True
    by = np.zeros_like(my); by[[b - 1 for b in y_borders if 0 < b < g.shape[0]]] = True
    across = np.concatenate([dx[mx & bx], dy[my & by]])
    inside = np.concatenate([dx[mx & ~bx], dy[my & ~by]])
    return float(across.mean() - inside.mean()) if len(across) and len(inside) else 0.0


def seam_report(gen, faces):
    """On whole held-out faces: MSE to I_s (0-255 units, inside the mask) tiled as in
    serving (overlap 32, ramps), and the seam jump of abutting 128² tiles without
    blending (where the paper's seams show) and of serving's tiling."""
    mse, seam_hard, seam_served = [], [], []
    for blurry, sharp, mask in faces:
        served = enhance(gen, blurry, mask, PATCH - OVERLAP, True)
        hard = enhance(gen, blurry, mask, PATCH, False)
        mse.append(float(((served - sharp) ** 2)[mask].mean()))
        # Hard tiles' borders: where one patch begins after another.
        rows, cols = tiles(mask, PATCH)
        seam_hard.append(seam_jump(hard, mask, cols[1:], rows[1:]))
        # Served: the middle of each overlap, where the weights cross.
        rows, cols = tiles(mask, PATCH - OVERLAP)
        sx, sy = [c + OVERLAP // 2 for c in cols[1:]], [r + OVERLAP // 2 for r in rows[1:]]
        seam_served.append(seam_jump(served, mask, sx, sy))
    mean = lambda v: float(np.mean(v)) if v else None
    return {"mse_tiled": mean(mse), "seam_hard_tiles": mean(seam_hard), "seam_served": mean(seam_served)}


def export(gen, out):
    dummy = torch.zeros(1, 3, PATCH, PATCH)
    torch.onnx.export(Exported(gen), (dummy,), os.path.join(out, "detailnet.onnx"), input_names=["patch"],
                      output_names=["residual"], opset_version=17, dynamo=False)


if __name__ == "__main__":
    main()
