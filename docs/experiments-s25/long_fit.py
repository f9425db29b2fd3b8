"""A longer fit of the DAgger data (session 25, measured): is the student 0.03 below its
teacher because one epoch a round under-fits the aggregate?

``python docs/experiments-s25/long_fit.py RUN OUT [--epochs 4]``: fits the pipeline's network
to every shard of RUN (``RUN/demos`` and each ``RUN/dagger/round-<r>/data``) for ``--epochs``
epochs, lr 5e-4 cosine to 5e-5 (the DAgger rounds' schedule, stretched over the epochs),
from the last round's fit. A round of the pipeline fits one epoch over the same aggregate.
Writes ``OUT/epoch-<k>.pt``; resumable by epoch.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from navkit.learning.imitation import FitConfig, fit_policy, shard_files

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    rounds = sorted((a.run / "dagger").glob("round-*"), key=lambda p: int(p.name[6:]))
    files = shard_files(a.run / "demos")
    for r in rounds:
        files += shard_files(r / "data")
    cnn = json.loads((a.run / "cnn" / "summary.json").read_text())["config"]
    fit = FitConfig(network=cnn["network"], epochs=a.epochs, lr=5e-4, lr_final=5e-5,
                    seed=a.seed, stop_weight=cnn["stop_weight"])
    init = rounds[-1] / "fit" / "epoch-1.pt"
    print(f"{len(files)} shards from {a.run}, init {init}", flush=True)
    res = fit_policy(a.out, files, fit, "cnn", init=init, threads=2)
    print(json.dumps(res["epochs"]), res["samples"])
