"""Held-out MSE and seam measure of the last saved checkpoints of both runs (the step-3500
models of REPORT.md): target/torch/bin/python models/detailnet/eval_checkpoint.py"""
import sys, json, torch, numpy as np
sys.path.insert(0, 'models/detailnet')
import train
torch.set_num_threads(2)
arrays, tr, test = train.load('target/detailnet-data')
faces = train.load_faces('target/detailnet-data')
out = {}
for t in ['residual', 'direct']:
    g = train.Generator(t); st = torch.load(f'target/detailnet-runs/{t}/checkpoint.pt', weights_only=False)
    g.load_state_dict(st['gen']); g.eval()
    out[t] = {'step': st['step'], 'test_mse': train.evaluate(g, arrays, test), 'quarter': train.evaluate(g, arrays, test[::4]),
              'seams': train.seam_report(g, faces)}
    print(t, out[t], flush=True)
json.dump(out, open('models/detailnet/eval_step3500.json', 'w'), indent=1)
