"""Session 23: how much the crowd's motion noise moves the pedestrians over a lookahead
branch (3 s). A training trial (88) is driven 2 s at 0.3 m/s; then three copies of it stand
still for 3 s: two on the trial's own random stream ("crowd", common random numbers) and one
on a re-seeded stream. Prints the pedestrians' position differences [m] between the copies.
Usage: crowd_noise.py"""
import numpy as np

from navkit.contract import Command
from navkit.eval.protocol import Decision, Trial
from navkit.learning.imitation import training_trials, trial_task
from navkit.sim.seeding import named_stream


def stand_still(trial, draw, decisions=60):
    """A copy of ``trial`` after ``decisions`` standing still, its crowd noise re-seeded
    unless ``draw`` is 0; the pedestrians' positions (n, 2) [m]."""
    clone = trial.fork()
    if draw:
        key = np.random.SeedSequence([trial.sim.seed.entropy, int(trial.snap.step), draw])
        clone.sim.rng("crowd").bit_generator.state = named_stream(key, "crowd").bit_generator.state
    gen = clone.leg_steps(0, False)
    next(gen)
    for _ in range(decisions):
        gen.send(Decision(Command(0.0, 0.0), 0.0))
    return clone.snap.ped_positions.copy()


if __name__ == "__main__":
    trial = Trial(trial_task(training_trials(1, 88, 2)[0]))
    gen = trial.leg_steps(0, False)
    next(gen)
    for _ in range(40):
        gen.send(Decision(Command(0.3, 0.0), 0.0))
    same_a, same_b, other = stand_still(trial, 0), stand_still(trial, 0), stand_still(trial, 1)
    d = np.hypot(*(same_a - other).T)
    print(f"{len(d)} pedestrians; same stream: max {np.abs(same_a - same_b).max():.4f} m; "
          f"re-seeded stream: mean {d.mean():.4f} m, max {d.max():.4f} m")
