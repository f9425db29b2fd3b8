"""Experiment E5 (session 22): drlvo PPO from the shipped run's DAgger policy at the
pipeline's settings (mixed training worlds) but 1,000,000 environment steps instead of
300,000, a selection at the start, at iteration 100 and at the end; capped at 75 min of
wall time. A scratch script: the settings are ppo_config's plus these replacements."""
import dataclasses
import sys
from pathlib import Path

import navkit.learning.ppo as ppo
from navkit.learning.pipeline import PipelineConfig, ppo_config

if __name__ == "__main__":
    out, kind = Path(sys.argv[1]), sys.argv[2]
    init = Path("/work/s19/run3/dagger/best.pt")
    cfg = dataclasses.replace(ppo_config(kind, PipelineConfig()), total_steps=1_000_000,
                              select_every=100, time_budget_s=4500.0)
    print(ppo.train_ppo(out, kind, init, cfg))
