"""Session 27's PPO variants: one PPO stage from a DAgger weight file at the pipeline's
settings (``ppo_config``) with the PPOConfig fields given as ``key=value`` replaced.

usage: python docs/experiments-s27/ppo_variant.py OUT KIND INIT [key=value ...]
e.g.   python docs/experiments-s27/ppo_variant.py /tmp/e1 drlvo RUN/dagger/best.pt gae_lambda=1.0

A scratch script (docs/learning.md, "Session 27"): it writes OUT/KIND as the pipeline's stage
would and prints the stage's summary.
"""
import dataclasses
import sys
from pathlib import Path

from navkit.learning.pipeline import PipelineConfig, ppo_config
from navkit.learning.ppo import train_ppo

if __name__ == "__main__":
    out, kind, init = Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
    base = ppo_config(kind, PipelineConfig())
    replaced = {}
    for pair in sys.argv[4:]:
        key, value = pair.split("=", 1)
        replaced[key] = type(getattr(base, key))(value)
    cfg = dataclasses.replace(base, **replaced)
    print(cfg)
    print(train_ppo(out, kind, init, cfg))
