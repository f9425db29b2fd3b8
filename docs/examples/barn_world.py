"""BARN-style worlds: generate one, read its difficulty, map it from scans, score runs, and
run the benchmark on two worlds.

Run from anywhere: ``python docs/examples/barn_world.py``.
"""

import tempfile

import numpy as np

from navkit.eval.barn_score import BarnRun, run_score, score_runs
from navkit.eval.barn_suite import barn_protocol, barn_rows, split_worlds
from navkit.eval.executors import make_executor
from navkit.eval.runner import evaluate, prepare
from navkit.eval.store import Store
from navkit.sim.engine import Simulation
from navkit.world.barn import barn_names, barn_world
from navkit.world.catalog import load_world
from navkit.world.mapping import ScanMapper, beam_angles

# 1. A world of the test split: generated on demand, the same on every machine.
world = barn_world("barn-305")
print(world.name, world.split, f"fill {world.fill}, {world.smoothing} smoothing iterations")
print(f"reference path {world.path_length:.2f} m -> optimal time {world.optimal_time():.2f} s")
for key, value in world.metrics.as_dict().items():
    print(f"  {key:>24}: {value:.3f}")
assert load_world("barn-305") == world.scenario  # what every navkit command loads
assert len(barn_names("test")) == 50

# 2. Unknown map: the robot maps what its lidar shows and plans on that.
scenario = world.scenario
sim = Simulation(scenario, seed=0)
snap = sim.reset()
mapper = ScanMapper.for_scenario(scenario)
angles = beam_angles(snap.scan_angle_min, snap.scan_angle_increment, len(snap.scan))
mapper.update(snap.odom_pose, snap.scan, angles, scenario.sensors.lidar.range_max)
path = mapper.plan(snap.odom_pose[:2], scenario.goals[0], inflation=0.35, time=snap.time)
print(f"after one scan: {int(mapper.occupied.sum())} obstacle cells, path of {len(path)} points")

# 3. The challenge's score of three made-up runs in this world.
t_opt = world.optimal_time()
runs = [BarnRun(world.name, True, 3.0 * t_opt, t_opt),  # fast: 1/4
        BarnRun(world.name, True, 6.0 * t_opt, t_opt),  # 1/6
        BarnRun(world.name, False, 40.0, t_opt)]  # a collision: 0
assert np.isclose(run_score(True, 6.0 * t_opt, t_opt), 1 / 6)
summary = score_runs(runs).overall
print(f"score {summary.mean:.4f} [{summary.low:.4f}, {summary.high:.4f}] over {summary.runs} runs")

# 4. The benchmark under the evaluation protocol (what `navkit eval --world barn` runs), here
#    on two test worlds with one run each, stored in a temporary results store.
worlds = split_worlds("test")[:2]
configs = [prepare("dwa", w, perception="ground-truth", protocol=barn_protocol())
           for w in worlds]
with tempfile.TemporaryDirectory() as tmp, Store(tmp) as store:
    report = evaluate(store, configs, trials=1, executor=make_executor(1, None))
    row = barn_rows(store, report.run_ids)[0]
print(f"dwa on {worlds}: score {row['barn_score']:.4f}, success {row['success_rate']:.2f}")
