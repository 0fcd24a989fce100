#!/usr/bin/env python3
"""Train caricNet (paper §4.2): flattened sketch + face maps -> lambda map.

    python3 models/caricnet/train.py --data DIR --out OUT \
        [--epochs N] [--minutes M] [--arch branches|concat|vertex] [--seed S]

DIR comes from `caric-datagen caricnet ... --view both` (models/caricnet/DATA.md):
DIR/front and DIR/side, each with ld.npy (N,3,64,64), lm.npy (N,1,..), sd.npy (N,2,..),
sm.npy (N,1,..), lambda.npy (N,1,..), float16, and samples.jsonl (one line per sample,
with its source photo).

One model serves both views (caricNet and caricNet-side): the view is a fifth input,
a constant channel beside the branches' outputs. The two sets share their faces and
lambda fields and differ only in the sketch maps, so one network learns the face's
part (L_d, L_m) once for both.

- Held-out split by source photo: every sample of a held-out photo (its mirror and
  identity variants included) is in the test set, none in training. obama.jpg and
  obama3.jpg are two crops of one photograph and always go together.
- Architecture (the paper's caricNet figure, scaled for CPU): each of the four input
  maps through its own branch of three conv+ReLU layers, concatenated into a U-Net
  generator with skip connections; a PatchGAN discriminator on (inputs, lambda);
  loss L1 + conditional GAN (Eq. 1-2), pix2pix weighting. `--arch concat` is the
  ablation caricNet-w/oTransform: the inputs concatenated straight into the U-Net.
  `--arch vertex` is caricNet-Vertex: branches as caricNet, but the face enters as
  its vertex positions flattened into a map (pos.npy, canonical mm) instead of L_d, L_m.
- Fixed seeds; a checkpoint after every epoch (`--out`/checkpoint.pt), resumed
  automatically; `--minutes` stops after the epoch that crosses the time limit.
- Exports `--out`/caricnet.onnx after the last epoch and `--out`/epoch<N>.onnx after
  each (inputs sd, sm, ld, lm -- or sd, sm, pos for `vertex` -- as 1xCx64x64 float32
  and view 1x1 (0 front, 1 side); output lambda 1x1x64x64) and writes `--out`/metrics.json (held-out MSE of the lambda maps,
  per epoch losses, timings).
CPU only; torch from PyPI.
"""

import argparse
import copy
import json
import os
import sys
import time

import numpy as np
import torch
import torch.nn as nn

# Run as a script: models/ holds the pix2pix pieces detailNet shares.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from pix2pix import PatchGAN, UNet, autocast, conv, gan_step, load_checkpoint, optimizers, save_checkpoint  # noqa: E402

SKETCH = [("sd", 2), ("sm", 1)]
FACE = {"laplacian": [("ld", 3), ("lm", 1)], "position": [("pos", 3)]}
# Magnitudes to order one: S_m is in mm (tens at most), L_m in 1/mm with a long
# tail at the layout's rim, positions in mm (within about +-100).
SCALE = {"sd": lambda t: t, "sm": lambda t: t / 10.0, "ld": lambda t: t,
         "lm": lambda t: torch.log1p(t / 0.05), "pos": lambda t: t / 50.0}


def inputs_for(arch):
    """The maps the network takes, in the ONNX model's input order (then view)."""
    return SKETCH + FACE["position" if arch == "vertex" else "laplacian"]
# Public-domain portraits of people who appear in no other photo (the group photos
# may share people between them, so they all stay on the training side).
HELD_OUT = {"biden.jpg", "astronaut.png"}
SAME_PERSON = {"obama3.jpg": "obama.jpg"}


class Branch(nn.Module):
    """Three conv + ReLU layers: the per-input transform of the caricNet figure."""

    def __init__(self, cin, width):
        super().__init__()
        self.net = nn.Sequential(conv(cin, width), nn.ReLU(True), conv(width, width), nn.ReLU(True),
                                 conv(width, width), nn.ReLU(True))

    def forward(self, x):
        return self.net(x)


class Generator(UNet):
    """Branches (or plain concatenation) into a 3-level U-Net; predicts log lambda."""

    def __init__(self, arch="branches", width=16, base=32):
        super().__init__()
        self.arch = arch
        self.inputs = inputs_for(arch)
        if arch == "concat":
            self.branches = None
            cin = sum(c for _, c in self.inputs) + 1
        else:
            self.branches = nn.ModuleList([Branch(c, width) for _, c in self.inputs])
            cin = width * len(self.inputs) + 1
        self.build_unet(cin, 1, base)

    def forward(self, *maps_and_view):
        """The input maps in `self.inputs` order, then the view (B, 1): 0 front, 1 side."""
        *maps, view = maps_and_view
        xs = [SCALE[name](t) for (name, _), t in zip(self.inputs, maps)]
        feats = xs if self.branches is None else [b(v) for b, v in zip(self.branches, xs)]
        sd = maps[0]
        # The view as a constant channel.
        feats.append(view.reshape(-1, 1, 1, 1).expand(-1, 1, sd.shape[2], sd.shape[3]).to(sd.dtype))
        return torch.exp(self.unet(torch.cat(feats, 1)))


def condition(t, inputs):
    """What the discriminator sees beside lambda: the inputs and the view."""
    view = t["view"].reshape(-1, 1, 1, 1).expand(-1, 1, 64, 64)
    return torch.cat([t[name] for name, _ in inputs] + [view], 1)


def predict(gen, t):
    return gen(*[t[name] for name, _ in gen.inputs], t["view"])


def person(photo):
    return SAME_PERSON.get(photo, photo)


def load(data, inputs):
    # In memory as float16 (2.3 GB a view for 30k samples): random batches
    # from a memory map were slower than the training steps themselves.
    parts, samples = [], []
    for v, view in enumerate(["front", "side"]):
        d = os.path.join(data, view)
        part = {k: np.load(os.path.join(d, f"{k}.npy")) for k, _ in inputs}
        part["lambda"] = np.load(os.path.join(d, "lambda.npy"))
        part["view"] = np.full((len(part["lambda"]), 1), v, dtype=np.float16)
        parts.append(part)
        with open(os.path.join(d, "samples.jsonl")) as f:
            samples += [json.loads(line) for line in f if line.strip()]
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    del parts
    held = {person(p) for p in HELD_OUT}
    test = np.array([i for i, s in enumerate(samples) if person(s["source"]) in held])
    train = np.array([i for i, s in enumerate(samples) if person(s["source"]) not in held])
    return arrays, train, test


def batch(arrays, idx):
    t = {k: torch.from_numpy(arrays[k][idx].astype(np.float32)) for k in arrays}
    t = {k: v.contiguous(memory_format=torch.channels_last) if v.dim() == 4 else v for k, v in t.items()}
    mask = (t["lambda"] > 0).float()  # the face layout; zero outside it
    return t, mask


def masked_mse(pred, target, mask):
    return float((((pred - target) ** 2) * mask).sum() / mask.sum().clamp(min=1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--arch", default="branches", choices=["branches", "concat", "vertex"])
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=2e-4)
    ap.add_argument("--l1-weight", type=float, default=100.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--width", type=int, default=8, help="channels of each input branch")
    ap.add_argument("--base", type=int, default=16, help="channels of the U-Net's first level")
    ap.add_argument("--fp32", action="store_true",
                    help="no bfloat16 autocast (it trained 2.3x faster on this machine's CPU)")
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    inputs = inputs_for(args.arch)
    arrays, train, test = load(args.data, inputs)
    gen = Generator(args.arch, args.width, args.base).to(memory_format=torch.channels_last)
    # 8x8 verdicts on the 64x64 maps.
    disc = PatchGAN(sum(c for _, c in inputs) + 2, args.base).to(memory_format=torch.channels_last)
    opt_g, opt_d = optimizers(gen, disc, args.lr)
    ckpt = os.path.join(args.out, "checkpoint.pt")
    history, start_epoch, spent = [], 0, 0.0
    state = load_checkpoint(ckpt, gen, disc, opt_g, opt_d)
    if state is not None:
        history, start_epoch, spent = state["history"], state["epoch"], state["seconds"]
        print(f"resumed after epoch {start_epoch} ({spent / 60:.1f} min)")
    params = sum(p.numel() for p in gen.parameters())
    print(f"{len(train)} training / {len(test)} held-out samples; generator {params / 1e6:.2f} M parameters")
    for epoch in range(start_epoch, args.epochs):
        t0 = time.time()
        rng = np.random.default_rng(args.seed * 1000 + epoch)
        order = rng.permutation(train)
        gen.train(); disc.train()
        sums = {"l1": 0.0, "gan": 0.0, "d": 0.0}
        steps = 0
        for k in range(0, len(order) - args.batch + 1, args.batch):
            t, mask = batch(arrays, order[k:k + args.batch])
            with autocast(not args.fp32):
                fake = predict(gen, t).float() * mask
            # Real (inputs, lambda) against (inputs, prediction); L1 to the true lambda map.
            loss_l1 = (torch.abs(fake - t["lambda"]) * mask).sum() / mask.sum()
            losses = gan_step(disc, opt_g, opt_d, condition(t, inputs), t["lambda"], fake, loss_l1, args.l1_weight,
                              not args.fp32)
            sums = {k: v + losses[k] for k, v in sums.items()}
            steps += 1
        test_mse = evaluate(gen, arrays, test)
        seconds = time.time() - t0
        spent += seconds
        entry = {"epoch": epoch + 1, "seconds": round(seconds, 1), **{k: v / max(steps, 1) for k, v in sums.items()},
                 "test_mse": test_mse}
        history.append(entry)
        print(json.dumps(entry), flush=True)
        save_checkpoint(ckpt, gen, disc, opt_g, opt_d, history=history, epoch=epoch + 1, seconds=spent)
        export(gen, os.path.join(args.out, f"epoch{epoch + 1}.onnx"))
        if spent > args.minutes * 60:
            break
    export(gen, os.path.join(args.out, "caricnet.onnx"))
    naive = evaluate(None, arrays, test)
    with open(os.path.join(args.out, "metrics.json"), "w") as f:
        json.dump({"arch": args.arch, "train_samples": int(len(train)), "test_samples": int(len(test)),
                   "held_out_photos": sorted(HELD_OUT), "generator_parameters": params, "minutes": spent / 60,
                   "width": args.width, "base": args.base, "bf16": not args.fp32, "seed": args.seed,
                   "history": history, "test_mse": history[-1]["test_mse"] if history else None,
                   "mse_units": "lambda (unitless) squared, averaged over the face layout's pixels",
                   "test_mse_lambda_one": naive}, f, indent=1)


@torch.no_grad()
def evaluate(gen, arrays, test, chunk=256):
    """Held-out MSE of the lambda map over the face layout, per view and in all
    (gen None: lambda = 1, the naiveDeform baseline's lambda)."""
    if gen is not None:
        gen.eval()
    sums = {"front": [0.0, 0.0], "side": [0.0, 0.0]}
    for k in range(0, len(test), chunk):
        t, mask = batch(arrays, test[k:k + chunk])
        pred = torch.ones_like(t["lambda"]) if gen is None else predict(gen, t)
        err = (((pred.float() - t["lambda"]) ** 2) * mask).sum(dim=(1, 2, 3))
        for v, name in enumerate(["front", "side"]):
            sel = t["view"][:, 0] == v
            sums[name][0] += float(err[sel].sum())
            sums[name][1] += float(mask[sel].sum())
    out = {name: s / max(c, 1.0) for name, (s, c) in sums.items()}
    out["all"] = sum(s for s, _ in sums.values()) / max(sum(c for _, c in sums.values()), 1.0)
    return out


def export(gen, path):
    # A copy: the training model keeps its channels-last layout and mode.
    gen = copy.deepcopy(gen).float().to(memory_format=torch.contiguous_format).eval()
    dummy = [torch.zeros(1, c, 64, 64) for _, c in gen.inputs] + [torch.zeros(1, 1)]
    torch.onnx.export(gen, tuple(dummy), path, input_names=[n for n, _ in gen.inputs] + ["view"],
                      output_names=["lambda"], opset_version=17, dynamo=False)


if __name__ == "__main__":
    main()
