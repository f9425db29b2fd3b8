"""Session 21: apply the PPO stages' new selection rule (commit of this session: the start
scored again on PPO's own selection trials, seeds from PPO_SELECT_SEED, and the last
iteration; no mid-stage candidate) to the finished drlvo and drl stages of a run folder.
PPO's training does not depend on its selections (they only copy a file to best.pt), so the
stage's start (dagger/best.pt) and its last iteration (current.pt, saved by the final
selection) are the two candidates the rule scores. Writes the scores into state.json,
summary.json and log.jsonl, best.pt, and a note into pipeline.json."""
import json, shutil, sys, time
from pathlib import Path
from navkit.learning.imitation import append_log, better, protocol_score
from navkit.learning.pipeline import PipelineConfig, ppo_config
from navkit.learning.weight_files import load_policy

NOTE = ("2026-12-24 (session 21): the drlvo and drl stages' selections were redone by "
        "docs/training-run-s19/reselect_s21.py under the new rule (the start and the last iteration scored on "
        "PPO's own selection trials, seeds from 21,000,000); their training is session 19's")


def main():
    run = Path(sys.argv[1])
    for kind in ("drlvo", "drl"):
        stage = run / kind
        cfg = ppo_config(kind, PipelineConfig())
        state = json.loads((stage / "state.json").read_text())
        summary = json.loads((stage / "summary.json").read_text())
        _, _, info = load_policy(stage / "current.pt", check_manifest=False)
        assert info["extra"]["ppo_steps"] == state["steps"], "current.pt is not the last iteration"
        recs = []
        start = stage / "start.pt"  # the start as the stage saved it (kind drlvo / drl)
        if not start.exists():
            assert state["best"]["steps"] == 0, "best.pt is not the start"
            shutil.copyfile(stage / "best.pt", start)
        for it, steps, path in ((0, 0, start),
                                (state["iteration"], state["steps"], stage / "current.pt")):
            t = time.perf_counter()
            s = protocol_score(path, kind, trials=cfg.select_trials, workers=cfg.workers,
                               goals=cfg.select_goals, seed=cfg.select_seed)
            rec = {"event": "select", "iteration": it, "steps": steps, "wall_s": state["wall_s"],
                   **s, "file": str(path), "score_s": time.perf_counter() - t,
                   "reselected": "session 21"}
            print(kind, steps, s, flush=True)
            recs.append(rec)
        best = recs[1] if better(recs[1], recs[0]) else recs[0]
        best["new_best"] = True
        shutil.copyfile(best["file"], stage / "best.pt")
        for r in recs:
            append_log(stage / "log.jsonl", r)
        state["earlier_scores"] = state["scores"]
        state["scores"], state["best"] = recs, best
        summary["best"] = best
        summary["config"] = summary["config"] | {"select_every": cfg.select_every,
                                                 "select_seed": cfg.select_seed}
        summary["notes"] = [NOTE]
        (stage / "state.json").write_text(json.dumps(state, indent=1))
        (stage / "summary.json").write_text(json.dumps(summary, indent=1))
    record = json.loads((run / "pipeline.json").read_text())
    record["notes"] = record.get("notes", []) + [NOTE]
    (run / "pipeline.json").write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
