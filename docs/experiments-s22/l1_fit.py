"""Experiment L1, the fit: DAgger round 5 of the shipped run (/work/s19/run3) as the pipeline
fits a round (one epoch over every shard so far, lr 5e-4 cosine to 5e-5, from the round-4
policy), on the new round's ``look`` or ``rvo`` shards of lookahead.py. The branched
decisions whose label the lookahead changed are repeated REPEAT times in both variants (the
same rows; only their labels differ), so the two fits see the same samples.
Usage: l1_fit.py COLLECT_DIR VARIANT REPEAT OUT [--run RUN] [--init WEIGHTS] [--more DIR ...]
[--seed SEED]
(session 23: --run its regenerated run; a second lookahead round adds --more the first
round's COLLECT_DIR, whose rows are repeated alike, and --init the first round's fit)"""
import argparse
import json
from pathlib import Path

import numpy as np

from navkit.learning.imitation import FitConfig, fit_policy, shard_files


def with_repeats(arrays, rows, repeat):
    """``arrays`` (a shard) with the samples ``rows`` appended ``repeat - 1`` more times."""
    if repeat <= 1 or not rows:
        return arrays
    rows = np.repeat(np.asarray(rows, dtype=int), repeat - 1)
    off = arrays["ped_offsets"]
    out = {k: np.concatenate([arrays[k], arrays[k][rows]])
           for k in ("lidar", "goal", "action", "episode")}
    ped_rc = [arrays["ped_rc"]] + [arrays["ped_rc"][off[r]:off[r + 1]] for r in rows]
    ped_v = [arrays["ped_v"]] + [arrays["ped_v"][off[r]:off[r + 1]] for r in rows]
    counts = np.concatenate([np.diff(off), np.diff(off)[rows]])
    out["ped_rc"] = np.concatenate(ped_rc)
    out["ped_v"] = np.concatenate(ped_v)
    out["ped_offsets"] = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return out


def round_shards(collect, variant, repeat, shards):
    """The shards of one lookahead collection, relabelled rows repeated; and their count."""
    new, relabelled = [], 0
    for rec_path in sorted((collect / "branches").glob("trial-*.json")):
        rec = json.loads(rec_path.read_text())
        rows = [b["index"] for b in rec["branches"] if b["relabelled"]]
        relabelled += len(rows)
        arrays = dict(np.load(collect / variant / f"{rec_path.stem}.npz"))
        p = shards / f"{collect.name}-{rec_path.stem}.npz"
        np.savez(p, **with_repeats(arrays, rows, repeat))
        new.append(p)
    return new, relabelled


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("collect", type=Path)
    ap.add_argument("variant", choices=["look", "rvo"])
    ap.add_argument("repeat", type=int)
    ap.add_argument("out", type=Path)
    ap.add_argument("--run", type=Path, default=Path("/work/s19/run3"))
    ap.add_argument("--init", type=Path, default=None, help="default: RUN/dagger/best.pt")
    ap.add_argument("--more", type=Path, nargs="*", default=[])
    ap.add_argument("--seed", type=int, default=5, help="the fit's seed (its batches and "
                    "validation split)")
    a = ap.parse_args()
    shards = a.out / "shards"
    shards.mkdir(parents=True, exist_ok=True)
    new, relabelled = [], 0
    for collect in a.more + [a.collect]:
        files, count = round_shards(collect, a.variant, a.repeat, shards)
        new += files
        relabelled += count
    files = shard_files(a.run / "demos")
    for r in range(1, 5):
        files += shard_files(a.run / "dagger" / f"round-{r}" / "data")
    cnn = json.loads((a.run / "cnn" / "summary.json").read_text())["config"]
    fit = FitConfig(network=cnn["network"], epochs=1, lr=5e-4, lr_final=5e-5, seed=a.seed,
                    stop_weight=cnn["stop_weight"])
    print(f"{a.variant}: {len(new)} new shards, {relabelled} relabelled rows x{a.repeat}, "
          f"{len(files)} old shards", flush=True)
    res = fit_policy(a.out / "fit", files + new, fit, "cnn",
                     init=a.init or a.run / "dagger" / "best.pt", threads=2)
    print(json.dumps(res["epochs"]), res["samples"])
