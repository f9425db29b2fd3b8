"""ORCA half-planes and the 2D / 3D linear programs, against geometry and brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from navkit.contract import TURTLEBOT2
from navkit.orca import orca_line, solve_orca
from navkit.planners import ORCAPlanner
from navkit.planners.common import time_to_collision
from navkit.planners.orca import forward_speed_interval
from navkit.testing import synthetic_observation


def _permitted(line: np.ndarray, v: np.ndarray) -> np.ndarray:
    """det(d, v - p) for velocities v (K, 2): >= 0 on the permitted side."""
    return line[2] * (v[..., 1] - line[1]) - line[3] * (v[..., 0] - line[0])


def _in_vo(p, v, r, tau) -> bool:
    return time_to_collision(p[0], p[1], v[0], v[1], r) < tau


def test_head_on_static_obstacle_known_line() -> None:
    # obstacle 2 m ahead, slightly left; robot at 1 m/s towards it; radius 1, horizon 4 s
    p = np.array([2.0, 0.2])
    line = orca_line(p[0], p[1], 1.0, 0.0, 1.0, 4.0, 0.1, 1.0, 1.0, 0.0)
    # nearest exit from the cone is over its right leg: the line is that leg, pointing inward
    d = math.hypot(*p)
    leg = math.sqrt(d * d - 1.0)
    right = np.array([p[0] * leg + p[1] * 1.0, -p[0] * 1.0 + p[1] * leg]) / (d * d)
    np.testing.assert_allclose(line[2:], -right, atol=1e-12)
    proj = np.dot([1.0, 0.0], right) * right
    np.testing.assert_allclose(line[:2], proj, atol=1e-12)
    assert _permitted(line, np.array([1.0, -1.0])) > 0 > _permitted(line, np.array([1.0, 0.0]))


@settings(max_examples=200, deadline=None)
@given(st.floats(-4, 4), st.floats(-4, 4), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5),
       st.floats(0.2, 1.0), st.floats(0.5, 5.0))
@example(1.0, 0.3868053253448136, 0.0, 0.4375, 1.0, 1.0)  # v on the cut-off arc: u = 0
def test_full_responsibility_half_plane_excludes_the_truncated_vo(px, py, vx, vy, r, tau):
    p = np.array([px, py])
    assume(np.hypot(px, py) > r + 0.05)
    line = orca_line(px, py, vx, vy, r, tau, 0.1, 1.0, vx, vy)  # obstacle at rest
    n = np.array([-line[3], line[2]])
    q = line[:2]
    # the line touches the VO: just inside it is in the VO (unless on the truncation edge),
    # just outside it is free
    assert not _in_vo(p, q + 1e-6 * n, r, tau)
    # every permitted velocity is outside the VO
    rng = np.random.default_rng(int(1000 * (px + 7 * py)) % 2**32)
    cand = rng.uniform(-4, 4, size=(400, 2))
    for c in cand[_permitted(line, cand) > 1e-9]:
        assert not _in_vo(p, c, r, tau)
    # and u is the smallest change of velocity that leaves the VO (brute force on a ring)
    v = np.array([vx, vy])
    u_len = np.hypot(*(q - v))
    if _in_vo(p, v, r, tau) and u_len > 1e-9:  # (u = 0: v lies on the VO's boundary)
        ang = np.linspace(0, 2 * np.pi, 720, endpoint=False)
        ring = v + (u_len * 0.98) * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        assert all(_in_vo(p, c, r, tau) for c in ring)
    else:
        assert _permitted(line, v[None])[0] >= -1e-9


def test_overlap_case_separates_within_one_period() -> None:
    p = np.array([0.3, 0.1])
    r, dt = 0.6, 0.1
    line = orca_line(p[0], p[1], 0.2, 0.0, r, 2.0, dt, 1.0, 0.2, 0.0)
    rng = np.random.default_rng(0)
    cand = rng.uniform(-10, 10, size=(5000, 2))
    ok = cand[_permitted(line, cand) > 1e-9]
    assert len(ok) > 100
    assert (np.hypot(ok[:, 0] * dt - p[0], ok[:, 1] * dt - p[1]) >= r - 1e-9).all()


def _random_lines(rng, n, feasible_point=None):
    lines = np.empty((n, 4))
    for i in range(n):
        a = rng.uniform(0, 2 * np.pi)
        d = np.array([np.cos(a), np.sin(a)])
        pt = rng.uniform(-1, 1, 2)
        if feasible_point is not None and _permitted(np.r_[pt, d], feasible_point[None])[0] < 0:
            d = -d
        lines[i] = np.r_[pt, d]
    return lines


def _grid(radius, step):
    xs = np.arange(-radius, radius + step, step)
    g = np.stack(np.meshgrid(xs, xs), axis=-1).reshape(-1, 2)
    return g[np.hypot(g[:, 0], g[:, 1]) <= radius]


@pytest.mark.parametrize("seed", range(30))
def test_lp_matches_brute_force_when_feasible(seed: int) -> None:
    rng = np.random.default_rng(seed)
    radius = 1.5
    c = rng.uniform(-0.5, 0.5, 2)
    lines = _random_lines(rng, int(rng.integers(1, 8)), feasible_point=c)
    pref = rng.uniform(-2.5, 2.5, 2)
    v, feasible = solve_orca(lines, 0, radius, pref)
    assert feasible
    assert np.hypot(*v) <= radius + 1e-9
    assert all(_permitted(line, v[None])[0] >= -1e-9 for line in lines)
    g = _grid(radius, 0.005)
    ok = np.all([_permitted(line, g) >= 0 for line in lines], axis=0)
    best = np.min(np.hypot(*(g[ok] - pref).T))
    assert np.hypot(*(v - pref)) <= best + 1e-9


@pytest.mark.parametrize("seed", range(20))
def test_lp3_minimises_the_largest_violation(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    radius = 1.0
    lines = _random_lines(rng, int(rng.integers(3, 9)))
    pref = rng.uniform(-1, 1, 2)
    v, feasible = solve_orca(lines, 0, radius, pref)
    g = _grid(radius, 0.004)
    violation = np.max([-_permitted(line, g) for line in lines], axis=0)
    best = max(violation.min(), 0.0)
    got = max(max(-_permitted(line, v[None])[0] for line in lines), 0.0)
    assert np.hypot(*v) <= radius + 1e-9
    if feasible:
        assert got <= 1e-9
    else:
        assert best > 0.0
        assert got <= best + 1e-6


def test_lp3_keeps_the_hard_lines() -> None:
    # rows [px, py, dx, dy], permitted on the left of d
    hard = np.array([[-0.2, 0.0, 0.0, 1.0]])   # x <= -0.2
    soft = np.array([[0.5, 0.0, 0.0, -1.0],    # x >= 0.5
                     [0.0, 0.3, 1.0, 0.0]])    # y >= 0.3
    v, feasible = solve_orca(np.vstack([hard, soft]), 1, 2.0, np.array([1.0, 0.0]))
    assert not feasible
    assert v[0] <= -0.2 + 1e-9
    # the least possible largest violation of the soft lines: 0.7, from x >= 0.5
    worst = max(-_permitted(line, v[None])[0] for line in soft)
    assert worst == pytest.approx(0.7)


def test_opposite_half_planes_meet_in_the_middle() -> None:
    lines = np.array([[0.5, 0.0, 0.0, -1.0], [-0.5, 0.0, 0.0, 1.0]])  # x >= 0.5, x <= -0.5
    v, feasible = solve_orca(lines, 0, 1.0, np.array([0.3, 0.2]))
    assert not feasible and abs(v[0]) < 1e-9


@pytest.mark.parametrize("seed", range(10))
def test_forward_speed_interval_matches_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lines = _random_lines(rng, 4, feasible_point=np.array([rng.uniform(0, 0.5), 0.0]))
    lo, hi = forward_speed_interval(lines, 0.0, 0.5)
    s = np.linspace(0.0, 0.5, 5001)
    pts = np.stack([s, np.zeros_like(s)], axis=1)
    ok = np.all([_permitted(line, pts) >= 0 for line in lines], axis=0)
    assert lo <= hi
    assert abs(s[ok].min() - lo) < 2e-4 and abs(s[ok].max() - hi) < 2e-4


def test_orca_planner_sidesteps_a_head_on_pedestrian() -> None:
    planner = ORCAPlanner()
    planner.reset(TURTLEBOT2, np.array([8.0, 0.0]), seed=0)
    obs = synthetic_observation((0.0, 0.0, 0.0), (8.0, 0.0), twist=(0.5, 0.0),
                                pedestrians=np.array([[2.5, 0.05, -1.2, 0.0]]))
    cmd = planner.act(obs)
    assert cmd.debug is not None and cmd.debug.info["feasible"] == 1.0
    assert abs(cmd.debug.sample[1]) > 0.05  # the chosen velocity leaves the straight line
    assert cmd.w != 0.0
