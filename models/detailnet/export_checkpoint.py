"""Exports a training checkpoint of detailNet as served (OUT/detailnet.onnx), for
the step that held out best when the last one did not (GAN swings):

    target/torch/bin/python models/detailnet/export_checkpoint.py CHECKPOINT.pt OUT_DIR [--target residual]
"""
import argparse
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import train  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("out")
    ap.add_argument("--target", default="residual", choices=["residual", "direct"])
    args = ap.parse_args()
    state = torch.load(args.checkpoint, weights_only=False)
    gen = train.Generator(args.target)
    gen.load_state_dict(state["gen"])
    os.makedirs(args.out, exist_ok=True)
    train.export(gen.float().eval(), args.out)
    print(f"step {state['step']} → {os.path.join(args.out, 'detailnet.onnx')}")


if __name__ == "__main__":
    main()
