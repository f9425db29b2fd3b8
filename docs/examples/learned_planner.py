"""Drive the shipped DRL-VO policy through one leg of the training environment.

The environment (``navkit/DRLVO-v0``) is a thin adapter over the evaluation protocol's legs:
here the lobby with 10 pedestrians, a random goal sequence drawn from the seed, MHT
perception. The policy decides on the same Observation a planner receives
(``env.observation_``).
"""

import numpy as np

from navkit.learning.env import DRLVOEnv, command_to_action
from navkit.learning.features import drlvo_features
from navkit.learning.policies import DRLVOPlanner

env = DRLVOEnv(peds=10, legs=1)
planner = DRLVOPlanner()
features, info = env.reset(seed=2024)
planner.reset(env.spec_, env.trial_.goals[env.leg_], seed=0)
total, steps, outcome = 0.0, 0, None
while outcome is None:
    cmd = planner.act(env.observation_)
    features, reward, terminated, truncated, info = env.step(
        command_to_action(cmd.v, cmd.w, env.spec_.v_max, env.spec_.w_max))
    total += reward
    steps += 1
    outcome = info["outcome"]
print(f"drlvo: {outcome} after {steps} steps ({steps * 0.05:.1f} s), return {total:.1f}")

f = drlvo_features(env.observation_)
print("network input:", f.image().shape, "+ sub-goal", np.round(f.goal, 2))
