"""Session 23, experiment S1: a uniform weight average ("model soup", Wortsman et al., ICML
2022) of imitation fits that share their initialisation, to take out the round-to-round
variance of a single fit. Averages every floating-point tensor of the files' state dicts
(batch-norm running statistics included; integer counters are taken from the first file).
Usage: soup.py OUT FILE FILE [FILE ...]"""
import sys
from pathlib import Path

import torch

from navkit.learning.weight_files import load_policy, save_policy

if __name__ == "__main__":
    out, files = Path(sys.argv[1]), sys.argv[2:]
    models = [load_policy(f, check_manifest=False) for f in files]
    first, features, info = models[0]
    states = [m[0].state_dict() for m in models]
    soup = {}
    for k, v in states[0].items():
        soup[k] = (torch.stack([s[k].float() for s in states]).mean(0).to(v.dtype)
                   if v.is_floating_point() else v.clone())
    first.load_state_dict(soup)
    save_policy(first, out, info["kind"], features, {"soup_of": files})
    print(f"{out}: the mean of {len(files)} files")
