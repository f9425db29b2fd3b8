"""The ORCA crowd's obstacle half-planes (RVO2's obstacle ORCA lines) against walls."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.crowd.orca_crowd import OrcaCrowdParams, orca_velocities, pack_orca_params
from navkit.scenario import WorldGeometry
from navkit.world.static_index import StaticIndex
from navkit.world.static_map import StaticMap

RADIUS = 0.35
WALL = ((-3.0, 0.0), (3.0, 0.0))  # a 6 m wall along x


def _index(walls):
    geo = WorldGeometry(bounds=(-10.0, -10.0, 10.0, 10.0), walls=[list(w) for w in walls])
    return StaticIndex.build(StaticMap.from_geometry(geo)).arrays()


def _choose(index, pos, vel, pref, max_speed, params=None, dt=0.05):
    pos = np.atleast_2d(np.asarray(pos, dtype=float))
    n = pos.shape[0]
    out, _ = orca_velocities(
        pos, np.atleast_2d(np.asarray(vel, dtype=float)),
        np.atleast_2d(np.asarray(pref, dtype=float)), np.zeros(n), np.zeros(n, dtype=bool),
        np.array([50.0, 50.0]), np.zeros(2), 0.3, RADIUS, np.full(n, float(max_speed)), dt,
        *index, pack_orca_params(params or OrcaCrowdParams()))
    return out


def _segment_distance(p, q, a, b):
    """Distance [m] between segments p-q and a-b."""
    p, q, a, b = (np.asarray(x, dtype=float) for x in (p, q, a, b))

    def point_seg(x, s0, s1):
        e = s1 - s0
        ll = float(e @ e)
        u = 0.0 if ll == 0.0 else min(1.0, max(0.0, float((x - s0) @ e) / ll))
        return float(np.hypot(*(x - s0 - u * e)))

    def cross(o, u, v):
        return (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])

    if (cross(p, q, a) * cross(p, q, b) < 0.0) and (cross(a, b, p) * cross(a, b, q) < 0.0):
        return 0.0
    return min(point_seg(p, a, b), point_seg(q, a, b), point_seg(a, p, q), point_seg(b, p, q))


def _oblique_states(rng, n):
    """Pedestrians 0.5-2 m from the wall, heading towards it at 20-70 deg, 0.5-1.5 m/s."""
    x = rng.uniform(-3.0, 3.0, n)
    side = rng.choice([-1.0, 1.0], n)
    y = side * rng.uniform(0.5, 2.0, n)
    angle = np.radians(rng.uniform(20.0, 70.0, n))
    along = rng.choice([-1.0, 1.0], n)
    speed = rng.uniform(0.5, 1.5, n)
    vel = np.stack([along * np.cos(angle), -side * np.sin(angle)], axis=1) * speed[:, None]
    return np.stack([x, y], axis=1), vel, speed


def test_chosen_velocities_stay_off_the_wall_for_the_obstacle_horizon():
    rng = np.random.default_rng(17)
    index = _index([WALL])
    tau = OrcaCrowdParams().obstacle_horizon
    pos, vel, speed = _oblique_states(rng, 500)
    alone = OrcaCrowdParams(max_neighbours=0)  # 500 independent pedestrians in one call
    n = len(pos)
    out, _ = orca_velocities(pos, vel, vel, np.zeros(n), np.zeros(n, dtype=bool),
                             np.array([50.0, 50.0]), np.zeros(2), 0.3, RADIUS, 1.3 * speed,
                             0.05, *index, pack_orca_params(alone))
    safe = sum(_segment_distance(pos[i], pos[i] + tau * out[i], *WALL) >= RADIUS - 1e-6
               for i in range(n))
    assert safe / len(pos) >= 0.99, f"{safe} of {len(pos)} states stay off the wall"


def test_the_worked_example_slows_the_approach_as_rvo2_does():
    # 0.9 m from the wall, heading 45 deg towards it at 1 m/s: RVO2 (pyrvo 0.4.3) chooses
    # (0.707, -0.55), whose 0.35 m disc touches the wall after exactly the horizon (1 s)
    v0 = np.array([math.sqrt(0.5), -math.sqrt(0.5)])
    v = _choose(_index([WALL]), [0.0, 0.9], v0, v0, 1.3)[0]
    np.testing.assert_allclose(v, [math.sqrt(0.5), -0.55], atol=1e-9)


def test_a_wall_beyond_the_reachable_range_adds_no_constraint():
    v0 = np.array([0.0, -1.0])
    v = _choose(_index([WALL]), [0.0, 1.9], v0, v0, 1.0)[0]  # 1 s at 1 m/s + 0.35 m < 1.9 m
    np.testing.assert_allclose(v, v0)


def test_a_pedestrian_touching_the_wall_may_not_move_into_it():
    v = _choose(_index([WALL]), [0.5, 0.3], [0.0, -1.0], [0.5, -1.0], 1.5)[0]
    assert v[1] >= -1e-9
    assert v[0] == pytest.approx(0.5)


def _rvo2_new_velocities(pos, vel, pref, max_speed, walls, params, dt):
    pyrvo = pytest.importorskip("pyrvo")
    p = params
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(dt)
    for i in range(len(pos)):
        sim.add_agent(list(pos[i]), p.neighbour_range, p.max_neighbours, p.time_horizon,
                      p.obstacle_horizon, RADIUS, max_speed, list(vel[i]))
        sim.set_agent_pref_velocity(i, list(pref[i]))
    for w in walls:
        sim.add_obstacle([list(w[0]), list(w[1])])
    sim.process_obstacles()
    sim.do_step()
    out = []
    for i in range(len(pos)):
        v = sim.get_agent_velocity(i)
        out.append((v.x, v.y))
    return np.array(out)


def test_new_velocities_match_rvo2_with_a_wall():
    pytest.importorskip("pyrvo")
    rng = np.random.default_rng(3)
    params = OrcaCrowdParams()
    index = _index([WALL])
    max_speed, dt = 1.6, 0.05
    worst = 0.0
    for _ in range(100):
        n = int(rng.integers(1, 5))
        pos, vel, _ = _oblique_states(rng, n)
        pos += rng.normal(0.0, 0.3, pos.shape)
        pos[:, 1] = np.where(np.abs(pos[:, 1]) < 0.4, 0.4 * np.sign(pos[:, 1] + 1e-12),
                             pos[:, 1])
        pref = vel + rng.normal(0.0, 0.2, vel.shape)
        pref *= np.minimum(1.0, max_speed / np.hypot(*pref.T))[:, None]
        ours = _choose(index, pos, vel, pref, max_speed, params, dt)
        ref = _rvo2_new_velocities(pos, vel, pref, max_speed, [WALL], params, dt)
        worst = max(worst, float(np.max(np.abs(ours - ref))))
    assert worst < 1e-5, worst
