"""Experiment L1 (session 22): a DAgger round whose labels at the learner's critical decisions
come from lookahead in the true simulation (one step of approximate policy iteration,
Bertsekas' rollout algorithm), against the same round with the rvo teacher's labels.

The learner drives every leg. At each decision the teacher (rvo on the learner's MHT
Observation) labels it, as in a DAgger round. At a critical decision (a true pedestrian's
centre within CRIT_M of the robot's; a random share p_branch of them) the running trial is
deep-copied once per candidate command; each copy holds its candidate for HOLD decisions and
then lets the learner drive for the rest of HORIZON decisions. The copies share the crowd's
random streams (common random numbers), so they differ only by the candidate. A copy's
score: a counted collision -10 (-0.01 per decision it came earlier), the goal +5, else the
metres gained towards it. The teacher's command is tried first; only when it ends in a
contact are the others tried, and the best of them becomes the label if it avoids the
contact (else the teacher's label stays).

Each trial writes two shards with the same features: ``rvo/`` (teacher labels everywhere,
the control) and ``look/`` (lookahead labels at the branched decisions), and a record of
the branches. A scratch script, not in the package.
Usage: lookahead.py OUT TRIALS FIRST [WORKERS [LEGS]] [--learner WEIGHTS] [--p-branch P]
(session 22: OUT 16 88 2 10, the learner /work/s19/run3/dagger/best.pt; session 23's second
round: --learner the first round's fit and FIRST 104, the trials of a sixth DAgger round)
"""
import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from navkit.eval.protocol import Decision, Trial, resolve_planner
from navkit.eval.task import leg_seed
from navkit.learning.demos import DemoBuffer
from navkit.learning.env import command_to_action
from navkit.learning.features import FeatureConfig, drlvo_features
from navkit.learning.imitation import (
    TEACHER,
    learner_planner,
    pool_map,
    training_trials,
    trial_task,
)
from navkit.learning.lookahead import LookaheadConfig
from navkit.learning.lookahead import branch_score as fork_score

CRIT_M = 2.0
# the fork and its score are navkit.learning.lookahead's since session 23 (the same shards as
# this script's own copy of them wrote in session 22, checked on trial 88)
FORK = LookaheadConfig(near_m=CRIT_M, hold_s=0.5, horizon_s=3.0)
CANDIDATES = list(FORK.candidates)


def branch_score(trial, leg, cmd, student):
    return fork_score(trial, leg, cmd, student, FORK)


def lookahead_trial(job):
    spec, weights, out, p_branch = job
    rvo_path = Path(out) / "rvo" / f"trial-{spec.seed}.npz"
    look_path = Path(out) / "look" / f"trial-{spec.seed}.npz"
    rec_path = Path(out) / "branches" / f"trial-{spec.seed}.json"
    task = trial_task(spec)
    trial = Trial(task)
    teacher = resolve_planner(TEACHER)()
    student = learner_planner(weights)
    fcfg = FeatureConfig()
    buf_t, buf_l = DemoBuffer(), DemoBuffer()
    rng = np.random.default_rng([spec.seed, 7])
    branches, outcomes = [], []
    t0 = time.perf_counter()
    restarted = False
    for leg in range(spec.goals):
        goal = trial.goals[leg % len(trial.goals)].copy()
        seed = leg_seed(trial.seq, leg)
        teacher.reset(trial.spec, goal, seed=seed)
        student.reset(trial.spec, goal, seed=seed)
        buf_t.current_episode = buf_l.current_episode = leg
        gen = trial.leg_steps(leg, restarted)
        obs = next(gen)
        try:
            while True:
                lab = teacher.act(obs)
                a = student.act(obs)
                snap = trial.snap
                look = (lab.v, lab.w)
                if len(snap.ped_positions):
                    near = float(np.hypot(*(snap.ped_positions - snap.robot_pose[:2]).T).min())
                else:
                    near = math.inf
                if near < CRIT_M and rng.random() < p_branch:
                    scores = [branch_score(trial, leg, (lab.v, lab.w), student)]
                    cands = [(lab.v, lab.w)]
                    if scores[0] <= -5.0:  # the teacher's command ends in a contact
                        cands += [(a.v, a.w)] + CANDIDATES
                        scores += [branch_score(trial, leg, c, student) for c in cands[1:]]
                        best = int(np.argmax(scores))
                        if scores[best] > -5.0:
                            look = cands[best]
                    branches.append({"index": len(buf_t), "leg": leg, "step": int(snap.step),
                                     "near": near,
                                     "scores": [round(s, 3) for s in scores],
                                     "relabelled": look != (lab.v, lab.w)})
                f = drlvo_features(obs, fcfg)
                buf_t.add(f, command_to_action(lab.v, lab.w, 0.5, 2.0))
                buf_l.add(f, command_to_action(look[0], look[1], 0.5, 2.0))
                obs = gen.send(Decision(a, 0.0))
        except StopIteration as stop:
            res = stop.value
        outcomes.append(res.outcome)
        restarted = res.outcome != "success"
        if restarted and leg < spec.goals - 1:
            trial.restart(leg)
    for buf, p in ((buf_t, rvo_path), (buf_l, look_path)):
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = str(p) + ".tmp.npz"
        np.savez(tmp, **buf.arrays())
        Path(tmp).replace(p)
    rec = {"spec": [spec.world, spec.peds, spec.goals, spec.seed], "outcomes": outcomes,
           "samples": len(buf_t), "branches": branches, "wall_s": time.perf_counter() - t0}
    rec_path.parent.mkdir(parents=True, exist_ok=True)
    rec_path.write_text(json.dumps(rec))
    return {"seed": spec.seed, "samples": len(buf_t), "branched": len(branches),
            "relabelled": sum(b["relabelled"] for b in branches),
            "success": float(np.mean([o == "success" for o in outcomes])),
            "wall_s": rec["wall_s"]}


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("count", type=int)
    ap.add_argument("first", type=int)
    ap.add_argument("workers", type=int, nargs="?", default=2)
    ap.add_argument("goals", type=int, nargs="?", default=10)
    ap.add_argument("--learner", default="/work/s19/run3/dagger/best.pt")
    ap.add_argument("--p-branch", type=float, default=0.5)
    a = ap.parse_args()
    out = a.out
    specs = training_trials(a.count, a.first, a.goals)
    done = {p.stem for p in (out / "branches").glob("*.json")}
    jobs = [(s, a.learner, str(out), a.p_branch) for s in specs
            if f"trial-{s.seed}" not in done]
    print(f"{len(jobs)} trials to run", flush=True)
    pool_map(lookahead_trial, jobs, a.workers, lambda r: print(json.dumps(r), flush=True), 4)
