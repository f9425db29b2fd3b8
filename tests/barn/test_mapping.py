"""Unknown-map navigation: the scan-built costmap and replanning around an obstacle that only
the lidar reveals."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from navkit.contract import OccupancyGrid
from navkit.sim.autopilot import heading_controller
from navkit.sim.engine import Simulation
from navkit.world.mapping import ScanMapper, beam_angles, squared_distance_cells
from navkit.world.pure_pursuit import PurePursuit
from navkit.world.static_map import StaticMap

BOX = {"center": [5.0, 3.0], "size": [1.0, 2.4]}  # across the straight line start -> goal
INFLATION = 0.4


def densify(path: np.ndarray, step: float = 0.02) -> np.ndarray:
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(int(np.hypot(*(b - a)) / step), 1)
        out += [a + (b - a) * t for t in np.linspace(0, 1, n + 1)[1:]]
    return np.array(out)


def test_a_beam_clears_its_way_and_marks_its_return():
    m = ScanMapper((0.0, 0.0, 10.0, 2.0), 0.1)
    m.update(np.array([1.0, 1.05, 0.0]), np.array([3.0]), np.array([0.0]), range_max=10.0)
    row = 10
    assert m.occupied[row, 40] and m.occupied.sum() == 1  # the cell just past x = 4.0
    assert (m.logodds[row, 10:40] < 0).all()  # the cells the beam crossed
    assert (m.logodds[row, 41:] == 0).all() and (m.logodds[row + 1] == 0).all()
    m.update(np.array([1.0, 0.55, 0.0]), np.array([math.inf]), np.array([0.0]), range_max=10.0)
    assert (m.logodds[5, 10:50] < 0).all() and (m.logodds[5, 50:] == 0).all()  # 4 m cleared


def test_hysteresis_keeps_a_cell_until_enough_misses():
    m = ScanMapper((0.0, 0.0, 10.0, 2.0), 0.1)
    pose = np.array([1.0, 1.05, 0.0])
    m.update(pose, np.array([3.0]), np.array([0.0]), 10.0)
    for k in range(5):  # the obstacle has gone: beams now pass through its cell
        assert m.occupied[10, 40], f"freed after only {k} misses"
        m.update(pose, np.array([6.0]), np.array([0.0]), 10.0)
    assert not m.occupied[10, 40]  # 0.85 - 5 x 0.4 < -0.8


def test_squared_distances_match_scipy():
    rng = np.random.default_rng(3)
    for shape in [(1, 1), (4, 9), (37, 23)]:
        occ = rng.random(shape) < 0.05
        occ.flat[0] = True
        expected = ndimage.distance_transform_edt(~occ) ** 2
        assert np.allclose(squared_distance_cells(occ), expected)


def test_incremental_clearance_is_safe_and_exact_after_each_refresh():
    m = ScanMapper((0.0, 0.0, 6.0, 6.0), 0.05, free_refresh=4)
    rng = np.random.default_rng(1)
    angles = np.linspace(-2.3, 2.3, 90)
    for _ in range(24):
        pose = np.array([3 + rng.normal(0, 0.5), 3 + rng.normal(0, 0.5), rng.uniform(-3, 3)])
        ranges = np.where(rng.random(90) < 0.3, np.inf, rng.uniform(0.3, 2.5, 90))
        m.update(pose, ranges, angles, 10.0)
        full = np.minimum(squared_distance_cells(m.occupied), m._cap2)
        assert (m._d2 <= full + 1e-9).all()  # never more clearance than there is
        if m.scans_ % m.free_refresh == 0:
            assert np.array_equal(m._d2, full)
    grid = m.grid
    assert isinstance(grid, OccupancyGrid) and grid.resolution == 0.05
    assert (grid.clearance[m.occupied] < 0).all()


def test_replanning_schedule():
    m = ScanMapper((0.0, 0.0, 10.0, 6.0), 0.1, replan_period=1.0)
    assert m.should_replan(0.0, None, np.array([1.0, 3.0]), INFLATION)
    path = m.plan((1.0, 3.0), (9.0, 3.0), INFLATION, time=0.0)
    assert path is not None and np.allclose(path[[0, -1]], [(1, 3), (9, 3)])
    assert not m.should_replan(0.5, path, np.array([1.0, 3.0]), INFLATION)
    assert m.should_replan(1.0, path, np.array([1.0, 3.0]), INFLATION)


def test_scan_reveals_an_obstacle_missing_from_the_map(make_room):
    believed, truth = make_room(), make_room([BOX])
    start, goal = np.array([1.0, 3.0]), np.array([9.0, 3.0])
    # with the map, the path runs straight through where the box really is
    known = StaticMap.from_geometry(believed.world).occupancy_grid(0.1)
    known_path = known.plan(tuple(start), tuple(goal), INFLATION)
    true_map = StaticMap.from_geometry(truth.world)
    assert true_map.clearance(densify(known_path)).min() < 0
    # without it: nothing is known yet, so the first plan is straight too and not blocked
    mapper = ScanMapper.for_scenario(believed)
    first = mapper.plan(start, goal, INFLATION, time=0.0)
    assert first is not None and not mapper.path_blocked(first, INFLATION, start)
    # one scan of the real world shows the box's near face
    snap = Simulation(truth, seed=0).reset()
    angles = beam_angles(snap.scan_angle_min, snap.scan_angle_increment, len(snap.scan))
    mapper.update(snap.odom_pose, snap.scan, angles, truth.sensors.lidar.range_max)
    assert mapper.path_blocked(first, INFLATION, start)
    assert mapper.path_blocked(np.array([start, goal]), INFLATION, start)  # 2 points suffice
    assert mapper.should_replan(0.3, first, start, INFLATION)  # blocked: before the period
    replanned = mapper.plan(start, goal, INFLATION, time=0.3)
    assert replanned is not None
    face = densify(np.array([[4.5, 1.8], [4.5, 4.2]]))
    gaps = np.hypot(*(densify(replanned)[:, None, :] - face[None, :, :]).transpose(2, 0, 1))
    assert gaps.min() >= INFLATION - 0.1  # it goes round the face the scan showed


def drive_unknown(scenario, seed: int = 0, v_max: float = 0.6, limit_s: float = 40.0):
    """Drive with only odometry and lidar: map, replan, pure pursuit (1 m) + heading control."""
    sim = Simulation(scenario, seed=seed)
    snap = sim.reset()
    mapper = ScanMapper.for_scenario(scenario)
    angles = beam_angles(snap.scan_angle_min, snap.scan_angle_increment, len(snap.scan))
    goal = np.array(scenario.goals[0], dtype=float)
    path, pursuit, replans, trail = None, None, 0, []
    while snap.time < limit_s:
        pose = snap.odom_pose
        mapper.update(pose, snap.scan, angles, scenario.sensors.lidar.range_max)
        if mapper.should_replan(snap.time, path, pose[:2], INFLATION):
            new = mapper.plan(pose[:2], goal, INFLATION, time=snap.time)
            if new is not None:
                path, pursuit, replans = new, PurePursuit(new, 1.0), replans + 1
        sx, sy = pursuit.subgoal(pose[0], pose[1])
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = c * (sx - pose[0]) + s * (sy - pose[1]), -s * (sx - pose[0]) + c * (sy - pose[1])
        snap = sim.step(*heading_controller(dx, dy, v_max, sim.robot_spec.w_max))
        trail.append(snap.robot_pose[:2].copy())
        if snap.collisions:
            return False, np.array(trail), replans, mapper
        if np.hypot(*(snap.robot_pose[:2] - goal)) <= scenario.goal_tolerance:
            return True, np.array(trail), replans, mapper
    return False, np.array(trail), replans, mapper


def test_driving_without_the_map_goes_round_the_obstacle(make_room):
    truth = make_room([BOX])
    ok, trail, replans, mapper = drive_unknown(truth)
    assert ok, "did not reach the goal without a collision"
    assert replans >= 3
    crossing = trail[np.argmin(np.abs(trail[:, 0] - 5.0))]
    assert abs(crossing[1] - 3.0) > 1.2 + 0.3  # it passed beside the box, not through it
    x0, y0 = mapper.origin
    i, j = int((3.0 - y0) / 0.05), int((4.55 - x0) / 0.05)
    assert mapper.occupied[i - 2:i + 3, j - 2:j + 3].any()  # the box's face is on the map


def test_driving_a_barn_world_without_the_map():
    from navkit.world.barn import generate_world

    ok, trail, _, _ = drive_unknown(generate_world(300).scenario, limit_s=60.0)
    assert ok and trail[:, 1].max() > 12.0
