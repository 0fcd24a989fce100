"""Held-out MSE of detailNet ONNX models on one data set, split by how the level
was made (stretched along one axis or not), beside doing nothing:

    target/torch/bin/python models/detailnet/eval_onnx.py target/detailnet-data \\
        OLD.onnx NEW.onnx ...

MSE in 0-255 units per colour sample inside the face mask, against I_s, over
every held-out (`test`) patch of the set, each model run as served (0-255 patch
in, residual out; the result clamped to 0-255). Prints one JSON line per model.
"""
import json
import sys

import numpy as np
import onnxruntime as ort


def main():
    data, models = sys.argv[1], sys.argv[2:]
    samples = [json.loads(line) for line in open(f"{data}/samples.jsonl")]
    test = [i for i, s in enumerate(samples) if s["split"] == "test"]
    stretched = {i for i in test if max(samples[i].get("stretch", [1, 1])) > 1}
    x, y, m = (np.load(f"{data}/{k}.npy", mmap_mode="r") for k in ("blurry", "sharp", "mask"))
    groups = {"all": test, "stretched": [i for i in test if i in stretched], "not stretched": [i for i in test if i not in stretched]}

    def mse(pred_of):
        out = {}
        for name, idx in groups.items():
            err = count = 0.0
            for k in range(0, len(idx), 64):
                ids = idx[k:k + 64]
                xb, yb, mb = (a[ids].astype(np.float32) for a in (x, y, m))
                pred = pred_of(xb)
                err += float((((pred - yb) ** 2) * mb).sum())
                count += 3 * float(mb.sum())
            out[name] = round(err / max(count, 1.0), 3)
        return out

    print(json.dumps({"model": "doing nothing (I_b)", **mse(lambda xb: xb)}), flush=True)
    for path in models:
        sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
        name = sess.get_inputs()[0].name

        def run(xb):
            return np.clip(np.concatenate([xb[j:j + 1] + sess.run(None, {name: xb[j:j + 1]})[0] for j in range(len(xb))]), 0, 255)

        print(json.dumps({"model": path, **mse(run)}), flush=True)


if __name__ == "__main__":
    main()
