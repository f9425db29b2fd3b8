"""Experiment L1, the fit: DAgger round 5 of the shipped run (/work/s19/run3) as the pipeline
fits a round (one epoch over every shard so far, lr 5e-4 cosine to 5e-5, from the round-4
policy), on the new round's ``look`` or ``rvo`` shards of lookahead.py. The branched
decisions whose label the lookahead changed are repeated REPEAT times in both variants (the
same rows; only their labels differ), so the two fits see the same samples.
Usage: l1_fit.py COLLECT_DIR VARIANT REPEAT OUT"""
import json, sys
from pathlib import Path

import numpy as np

from navkit.learning.imitation import FitConfig, fit_policy, shard_files

RUN = Path("/work/s19/run3")


def with_repeats(arrays, rows, repeat):
    """``arrays`` (a shard) with the samples ``rows`` appended ``repeat - 1`` more times."""
    if repeat <= 1 or not rows:
        return arrays
    rows = np.repeat(np.asarray(rows, dtype=int), repeat - 1)
    off = arrays["ped_offsets"]
    out = {k: np.concatenate([arrays[k], arrays[k][rows]]) for k in ("lidar", "goal", "action", "episode")}
    ped_rc = [arrays["ped_rc"]] + [arrays["ped_rc"][off[r]:off[r + 1]] for r in rows]
    ped_v = [arrays["ped_v"]] + [arrays["ped_v"][off[r]:off[r + 1]] for r in rows]
    counts = np.concatenate([np.diff(off), np.diff(off)[rows]])
    out["ped_rc"] = np.concatenate(ped_rc)
    out["ped_v"] = np.concatenate(ped_v)
    out["ped_offsets"] = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return out


if __name__ == "__main__":
    collect, variant, repeat, out = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), Path(sys.argv[4])
    shards = out / "shards"
    shards.mkdir(parents=True, exist_ok=True)
    new = []
    relabelled = 0
    for rec_path in sorted((collect / "branches").glob("trial-*.json")):
        rec = json.loads(rec_path.read_text())
        rows = [b["index"] for b in rec["branches"] if b["relabelled"]]
        relabelled += len(rows)
        arrays = dict(np.load(collect / variant / f"{rec_path.stem}.npz"))
        p = shards / f"{rec_path.stem}.npz"
        np.savez(p, **with_repeats(arrays, rows, repeat))
        new.append(p)
    files = shard_files(RUN / "demos")
    for r in range(1, 5):
        files += shard_files(RUN / "dagger" / f"round-{r}" / "data")
    cnn = json.loads((RUN / "cnn" / "summary.json").read_text())["config"]
    fit = FitConfig(network=cnn["network"], epochs=1, lr=5e-4, lr_final=5e-5, seed=5,
                    stop_weight=cnn["stop_weight"])
    print(f"{variant}: {len(new)} new shards, {relabelled} relabelled rows x{repeat}, "
          f"{len(files)} old shards", flush=True)
    res = fit_policy(out / "fit", files + new, fit, "cnn", init=RUN / "dagger" / "best.pt",
                     threads=2)
    print(json.dumps(res["epochs"]), res["samples"])
