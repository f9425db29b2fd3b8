"""``navkit bench sim``: steps per second of the full simulation step.

Each row runs one world with a crowd size, a 1080-beam lidar, contacts on and the autopilot
driving the robot along its global path, on one core. As a baseline measured in the same
run, a plain numpy ray caster (every beam against every primitive, vectorised) casts one scan
of the same scene: ``vs_numpy_scan`` is how many full simulation steps fit in the time of
that one numpy scan.
"""

from __future__ import annotations

import time

import numpy as np

from navkit.scenario import Scenario
from navkit.sim.autopilot import Autopilot
from navkit.sim.engine import Simulation


def numpy_scan(ox: float, oy: float, angles: np.ndarray, segments: np.ndarray,
               circles: np.ndarray) -> np.ndarray:
    """Baseline ray casting in vectorised numpy: all beams x all primitives [m]."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)[:, None, :]
    p1 = segments[None, :, :2] - (ox, oy)
    e = segments[None, :, 2:] - segments[None, :, :2]
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (p1[..., 0] * e[..., 1] - p1[..., 1] * e[..., 0]) / den
        u = (p1[..., 0] * d[..., 1] - p1[..., 1] * d[..., 0]) / den
    t = np.where((t >= 0) & (u >= 0) & (u <= 1), t, np.inf).min(axis=1)
    w = circles[None, :, :2] - (ox, oy)
    b = (w * d).sum(-1)
    disc = b * b - (w * w).sum(-1) + circles[None, :, 2] ** 2
    with np.errstate(invalid="ignore"):
        tc = b - np.sqrt(disc)
    tc = np.where((disc >= 0) & (tc >= 0), tc, np.inf).min(axis=1)
    return np.minimum(t, tc)


def bench_sim(scenario: Scenario, peds: list[int], steps: int = 2000, warmup: int = 100,
              seed: int = 0) -> list[dict]:
    """One row per crowd size: peds, steps_per_s, real_time_factor, ms_per_step and the
    numpy-scan baseline."""
    rows = []
    for n in peds:
        sim = Simulation(scenario, peds=n, seed=seed)
        snap = sim.reset()
        pilot = Autopilot(sim)
        for _ in range(warmup):
            snap = sim.step(*pilot.command(snap))
        t0 = time.perf_counter()
        for _ in range(steps):
            snap = sim.step(*pilot.command(snap))
        elapsed = time.perf_counter() - t0
        # baseline: the same scene scanned once by plain numpy, timed over repeats
        circles = np.concatenate([sim.static_map.circles,
                                  np.c_[snap.ped_positions,
                                        np.full(len(snap.ped_positions), snap.ped_radius)]])
        x, y, th = snap.robot_pose
        angles = th + snap.scan_angle_min + snap.scan_angle_increment * np.arange(len(snap.scan))
        reps = 50
        t1 = time.perf_counter()
        for _ in range(reps):
            numpy_scan(x, y, angles, sim.static_map.segments, circles)
        numpy_ms = (time.perf_counter() - t1) / reps * 1e3
        step_ms = elapsed / steps * 1e3
        rows.append({
            "world": scenario.name, "peds": n, "beams": len(snap.scan), "steps": steps,
            "steps_per_s": round(steps / elapsed, 1),
            "real_time_factor": round(steps * sim.dt / elapsed, 1),
            "ms_per_step": round(step_ms, 3),
            "numpy_scan_ms": round(numpy_ms, 3),
            "vs_numpy_scan": round(numpy_ms / step_ms, 2),
        })
    return rows
