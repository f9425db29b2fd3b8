"""The dynamic window approach (Fox, Burgard & Thrun 1997) as in ROS ``dwa_local_planner``.

D. Fox, W. Burgard and S. Thrun, "The dynamic window approach to collision avoidance",
IEEE Robotics & Automation Magazine 4(1):23-33, 1997; scoring as in the ROS navigation stack's
``dwa_local_planner`` / ``base_local_planner``, with the parameters of the DRL-VO baseline
configuration as defaults.

Each decision:

1. A rolling local costmap ``costmap_size`` square at ``resolution`` centred on the robot is
   built from the newest scan (no memory): a cell holding a return is lethal (254), cells
   within the robot radius of one are inscribed (253), and up to ``inflation_radius`` the cost
   decays as ``252 exp(-cost_scaling_factor (d - radius))`` (costmap_2d's inflation layer).
2. Three wavefront (4-connected breadth-first) distance maps in cells, blocked by lethal and
   inscribed cells: to the local plan (the global path from its point nearest the robot until
   it leaves the costmap), to the local goal (the last free cell of the local plan) and to the
   "front" goal (the local goal moved ``forward_point_distance`` further along the direction
   from the robot to it).
3. Velocity samples: ``vx_samples`` x ``vtheta_samples`` (plus w = 0 when the window spans it)
   evenly within the dynamic window ``[v0 - a dt, v0 + a dt]`` of the current twist, the
   acceleration limits and the controller period ``dt``, clipped to the velocity limits;
   samples slower than ``min_trans_vel`` and turning slower than ``min_rot_vel`` are dropped.
4. Each sample is simulated at constant (v, w) for ``sim_time`` in steps of at most
   ``sim_granularity`` [m] and ``angular_sim_granularity`` [rad]; a trajectory through an
   inscribed or lethal cell is invalid. Its cost is
   ``0.5 res (path_distance_bias (D_path(end) + D_path(nose)) + goal_distance_bias
   (D_goal(end) + D_front(nose))) + occdist_scale max_k cost(p_k)``, with ``nose`` the point
   ``forward_point_distance`` ahead of the end pose; D_path(nose) (alignment) is dropped once
   the robot is within ``forward_point_distance`` of the local goal, as in ROS.
5. The cheapest valid sample is the command; none valid: stop (``debug.fallback``).

Departures from ROS: cells that a wavefront cannot reach cost ``n * n`` cells instead of
invalidating the trajectory; no oscillation or twirling critics; the costmap lives in the
robot frame; recovery behaviours are the episode loop's business.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation
from navkit.planners.base import Planner, PlannerParams
from navkit.planners.common import unicycle_rollout

LETHAL = 254
INSCRIBED = 253


@njit(cache=True)
def build_costmap(points: np.ndarray, n: int, resolution: float, robot_radius: float,
                  inflation_radius: float, cost_scaling_factor: float) -> np.ndarray:
    """Costmap (n, n) uint8 of obstacle points (M, 2) [m]; cell (0, 0) at (-n res / 2, -n res / 2).

    Row i covers y, column j covers x. Values as in costmap_2d: 254 lethal, 253 inscribed,
    decaying inflation to ``inflation_radius`` [m], 0 free.
    """
    half = 0.5 * n * resolution
    occupied = np.zeros((n, n), dtype=np.bool_)
    for k in range(points.shape[0]):
        j = int(math.floor((points[k, 0] + half) / resolution))
        i = int(math.floor((points[k, 1] + half) / resolution))
        if 0 <= i < n and 0 <= j < n:
            occupied[i, j] = True
    m = int(math.ceil(inflation_radius / resolution))
    kernel = np.zeros((2 * m + 1, 2 * m + 1), dtype=np.uint8)
    for di in range(-m, m + 1):
        for dj in range(-m, m + 1):
            d = math.hypot(di, dj) * resolution
            if di == 0 and dj == 0:
                kernel[di + m, dj + m] = LETHAL
            elif d <= robot_radius + 1e-9:
                kernel[di + m, dj + m] = INSCRIBED
            elif d <= inflation_radius + 1e-9:
                kernel[di + m, dj + m] = int(252.0 * math.exp(-cost_scaling_factor
                                                              * (d - robot_radius)))
    cost = np.zeros((n, n), dtype=np.uint8)
    for i in range(n):
        for j in range(n):
            if not occupied[i, j]:
                continue
            for di in range(max(-m, -i), min(m, n - 1 - i) + 1):
                for dj in range(max(-m, -j), min(m, n - 1 - j) + 1):
                    c = kernel[di + m, dj + m]
                    if c > cost[i + di, j + dj]:
                        cost[i + di, j + dj] = c
    return cost


@njit(cache=True)
def wavefront(cost: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """4-connected breadth-first distance in cells (n, n) int32 from ``seeds`` (K, 2) (i, j).

    Inscribed and lethal cells neither seed nor pass the wave; unreached cells are -1.
    """
    n = cost.shape[0]
    dist = np.full((n, n), -1, dtype=np.int32)
    queue = np.empty(n * n, dtype=np.int64)
    head = 0
    tail = 0
    for k in range(seeds.shape[0]):
        i, j = seeds[k, 0], seeds[k, 1]
        if 0 <= i < n and 0 <= j < n and cost[i, j] < INSCRIBED and dist[i, j] < 0:
            dist[i, j] = 0
            queue[tail] = i * n + j
            tail += 1
    di = (-1, 1, 0, 0)
    dj = (0, 0, -1, 1)
    while head < tail:
        idx = queue[head]
        head += 1
        i = idx // n
        j = idx % n
        for k in range(4):
            a = i + di[k]
            b = j + dj[k]
            if 0 <= a < n and 0 <= b < n and dist[a, b] < 0 and cost[a, b] < INSCRIBED:
                dist[a, b] = dist[i, j] + 1
                queue[tail] = a * n + b
                tail += 1
    return dist


@njit(cache=True)
def local_plan(path: np.ndarray, half: float, step: float) -> np.ndarray:
    """The path (K, 2) [m] from its point nearest the robot until it leaves the square window
    |x|, |y| < ``half``, resampled every ``step`` [m]; empty (0, 2) if that point is outside."""
    k = path.shape[0]
    if k == 0:
        return np.zeros((0, 2))
    best = math.inf
    seg = 0
    u_best = 0.0
    for s in range(max(k - 1, 1)):
        x1, y1 = path[s, 0], path[s, 1]
        x2, y2 = path[min(s + 1, k - 1), 0], path[min(s + 1, k - 1), 1]
        ex, ey = x2 - x1, y2 - y1
        ll = ex * ex + ey * ey
        u = min(1.0, max(0.0, -(x1 * ex + y1 * ey) / ll)) if ll > 0.0 else 0.0
        d = math.hypot(x1 + u * ex, y1 + u * ey)
        if d < best:
            best, seg, u_best = d, s, u
    length = 0.0
    for s in range(seg, k - 1):
        length += math.hypot(path[s + 1, 0] - path[s, 0], path[s + 1, 1] - path[s, 1])
    out = np.empty((int(length / step) + k + 2, 2))
    count = 0
    for s in range(seg, max(k - 1, seg + 1)):
        x1, y1 = path[s, 0], path[s, 1]
        x2, y2 = path[min(s + 1, k - 1), 0], path[min(s + 1, k - 1), 1]
        seg_len = math.hypot(x2 - x1, y2 - y1)
        u0 = u_best if s == seg else 0.0
        n_steps = int(math.ceil(seg_len * (1.0 - u0) / step)) if seg_len > 0.0 else 0
        for t in range(n_steps + 1):
            if t == 0 and s > seg:
                continue  # the segment's first point ended the previous segment
            u = u0 + (1.0 - u0) * t / n_steps if n_steps > 0 else u0
            x = x1 + u * (x2 - x1)
            y = y1 + u * (y2 - y1)
            if abs(x) >= half or abs(y) >= half:
                return out[:count]
            out[count, 0] = x
            out[count, 1] = y
            count += 1
    return out[:count]


@njit(cache=True)
def _cell(x: float, y: float, half: float, resolution: float, n: int) -> tuple[int, int]:
    i = min(max(int(math.floor((y + half) / resolution)), 0), n - 1)
    j = min(max(int(math.floor((x + half) / resolution)), 0), n - 1)
    return i, j


@njit(cache=True)
def score_samples(samples: np.ndarray, sim_time: float, granularity: float,
                  angular_granularity: float, cost: np.ndarray, d_path: np.ndarray,
                  d_goal: np.ndarray, d_front: np.ndarray, resolution: float,
                  forward_point_distance: float, path_bias: float, goal_bias: float,
                  occ_scale: float, alignment: bool) -> tuple[np.ndarray, np.ndarray]:
    """Total cost (S,) of each (v, w) sample (S, 2) and its validity (S,) (module docstring)."""
    n = cost.shape[0]
    half = 0.5 * n * resolution
    unreachable = n * n
    totals = np.full(samples.shape[0], math.inf)
    valid = np.zeros(samples.shape[0], dtype=np.bool_)
    for s in range(samples.shape[0]):
        v = samples[s, 0]
        w = samples[s, 1]
        steps = int(math.ceil(max(abs(v) * sim_time / granularity,
                                  abs(w) * sim_time / angular_granularity)))
        steps = max(steps, 1)
        ok = True
        worst = 0
        x = y = th = 0.0
        for k in range(1, steps + 1):
            t = sim_time * k / steps
            th = w * t
            if abs(w) < 1e-9:
                x = v * t
                y = 0.0
            else:
                x = v / w * math.sin(th)
                y = v / w * (1.0 - math.cos(th))
            i = int(math.floor((y + half) / resolution))
            j = int(math.floor((x + half) / resolution))
            if 0 <= i < n and 0 <= j < n:
                c = cost[i, j]
                if c >= INSCRIBED:
                    ok = False
                    break
                if c > worst:
                    worst = c
        if not ok:
            continue
        nx = x + forward_point_distance * math.cos(th)
        ny = y + forward_point_distance * math.sin(th)
        ie, je = _cell(x, y, half, resolution, n)
        i_n, j_n = _cell(nx, ny, half, resolution, n)
        dp_end = d_path[ie, je] if d_path[ie, je] >= 0 else unreachable
        dg_end = d_goal[ie, je] if d_goal[ie, je] >= 0 else unreachable
        df_nose = d_front[i_n, j_n] if d_front[i_n, j_n] >= 0 else unreachable
        total = path_bias * dp_end + goal_bias * (dg_end + df_nose)
        if alignment:
            dp_nose = d_path[i_n, j_n] if d_path[i_n, j_n] >= 0 else unreachable
            total += path_bias * dp_nose
        totals[s] = 0.5 * resolution * total + occ_scale * worst
        valid[s] = True
    return totals, valid


def _axis_samples(lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` values evenly over [lo, hi], plus 0 when the interval spans it (ROS)."""
    values = np.linspace(lo, hi, n) if n > 1 and hi > lo else np.array([0.5 * (lo + hi)])
    if lo < 0.0 < hi:
        values = np.append(values, 0.0)
    return np.unique(values)


def _window(x0: float, acc: float, dt: float, lo: float, hi: float) -> tuple[float, float]:
    a = max(lo, x0 - acc * dt)
    b = min(hi, x0 + acc * dt)
    if a > b:  # current value outside the limits: the nearest limit
        a = b = min(max(x0, lo), hi)
    return a, b


class DWAPlanner(Planner, name="dwa",
                 paper="Fox, Burgard & Thrun, The dynamic window approach to collision "
                       "avoidance, IEEE RA Magazine 1997 (as ROS dwa_local_planner)"):
    """Dynamic window approach on a local costmap from the scan, scored like ROS DWA."""

    class Params(PlannerParams):
        sim_time: float = Field(1.0, gt=0, description="forward simulation time of each "
                                "sample [s]")
        vx_samples: int = Field(6, ge=1, le=100, description="number of forward speed samples "
                                "[-]")
        vtheta_samples: int = Field(20, ge=1, le=200, description="number of turn rate samples "
                                    "[-]")
        path_distance_bias: float = Field(64.0, ge=0, description="weight of the distance to "
                                          "the local plan [1/m]")
        goal_distance_bias: float = Field(24.0, ge=0, description="weight of the distance to "
                                          "the local goal [1/m]")
        occdist_scale: float = Field(0.5, ge=0, description="weight of the largest costmap cost "
                                     "along the trajectory [1/cost]")
        forward_point_distance: float = Field(0.5, ge=0, description="distance of the scored "
                                              "point ahead of the trajectory end [m]")
        sim_granularity: float = Field(0.025, gt=0, description="largest step between checked "
                                       "trajectory points [m]")
        angular_sim_granularity: float = Field(0.1, gt=0, description="largest turn between "
                                               "checked trajectory points [rad]")
        min_trans_vel: float = Field(0.1, ge=0, description="samples slower than this that also "
                                     "turn slower than min_rot_vel are dropped (when that "
                                     "drops them all, each limit is capped at what the "
                                     "dynamic window reaches) [m/s]")
        min_rot_vel: float = Field(0.4, ge=0, description="see min_trans_vel [rad/s]")
        costmap_size: float = Field(4.0, gt=0, description="side of the square local costmap "
                                    "centred on the robot [m]")
        resolution: float = Field(0.05, gt=0, description="costmap cell size [m]")
        inflation_radius: float = Field(0.5, ge=0, description="obstacle inflation radius [m]")
        cost_scaling_factor: float = Field(10.0, ge=0, description="decay rate of the inflation "
                                           "cost beyond the robot radius [1/m]")
        controller_period: float | None = Field(None, gt=0, description="period used for the "
                                                "dynamic window [s]; None: the observation's "
                                                "control period dt (ROS config: 0.2)")

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        n = max(int(round(p.costmap_size / p.resolution)), 2)
        half = 0.5 * n * p.resolution
        points = obs.scan.points()
        cost = build_costmap(np.ascontiguousarray(points), n, p.resolution, robot.radius,
                             max(p.inflation_radius, robot.radius), p.cost_scaling_factor)
        plan = local_plan(np.ascontiguousarray(obs.path, dtype=float), half,
                          0.5 * p.resolution)
        if plan.shape[0] == 0:  # off the path (or none): head for the sub-goal instead
            plan = local_plan(np.array([[0.0, 0.0], [float(obs.subgoal[0]),
                                                     float(obs.subgoal[1])]]),
                              half, 0.5 * p.resolution)
        cells = np.floor((plan[:, ::-1] + half) / p.resolution).astype(np.int64)
        free = cost[cells[:, 0], cells[:, 1]] < INSCRIBED
        d_path = wavefront(cost, cells)
        goal_idx = int(np.nonzero(free)[0][-1]) if free.any() else len(plan) - 1
        goal = plan[goal_idx]
        d_goal = wavefront(cost, cells[goal_idx:goal_idx + 1])
        goal_dist = math.hypot(float(goal[0]), float(goal[1]))
        front = goal.copy()
        if goal_dist > 1e-9:
            front += p.forward_point_distance * goal / goal_dist
        fi, fj = (int(math.floor((front[1] + half) / p.resolution)),
                  int(math.floor((front[0] + half) / p.resolution)))
        if 0 <= fi < n and 0 <= fj < n and cost[fi, fj] < INSCRIBED:
            d_front = wavefront(cost, np.array([[fi, fj]], dtype=np.int64))
        else:
            d_front = d_goal

        dt = p.controller_period if p.controller_period is not None else max(float(obs.dt),
                                                                                 1e-3)
        v0, w0 = float(obs.twist[0]), float(obs.twist[1])
        v_lo, v_hi = _window(v0, robot.acc_v, dt, robot.v_min, robot.v_max)
        w_lo, w_hi = _window(w0, robot.acc_w, dt, -robot.w_max, robot.w_max)
        vs = _axis_samples(v_lo, v_hi, p.vx_samples)
        ws = _axis_samples(w_lo, w_hi, p.vtheta_samples)
        grid = np.stack(np.meshgrid(vs, ws, indexing="ij"), axis=-1).reshape(-1, 2)
        keep = (np.abs(grid[:, 0]) + 1e-9 >= p.min_trans_vel) | \
               (np.abs(grid[:, 1]) + 1e-9 >= p.min_rot_vel)
        if not keep.any():
            # from rest at a high control rate (20 Hz: 0.05 m/s reachable) the ROS minimum
            # speeds would drop every sample: cap them at what the window reaches
            min_v = min(p.min_trans_vel, max(abs(v_lo), abs(v_hi)))
            min_w = min(p.min_rot_vel, max(abs(w_lo), abs(w_hi)))
            keep = (np.abs(grid[:, 0]) + 1e-9 >= min_v) | (np.abs(grid[:, 1]) + 1e-9 >= min_w)
        samples = np.ascontiguousarray(grid[keep])
        totals, valid = score_samples(samples, p.sim_time, p.sim_granularity,
                                      p.angular_sim_granularity, cost, d_path, d_goal, d_front,
                                      p.resolution, p.forward_point_distance,
                                      p.path_distance_bias, p.goal_distance_bias,
                                      p.occdist_scale, goal_dist > p.forward_point_distance)
        if not valid.any():
            v, w = robot.clip(0.0, 0.0)
            return Command(v, w, CommandDebug(fallback="no valid trajectory",
                                              info={"samples": float(len(samples))}))
        best = int(np.argmin(totals))
        v, w = robot.clip(float(samples[best, 0]), float(samples[best, 1]))
        traj = unicycle_rollout(v, w, p.sim_time / 10, 10)
        return Command(v, w, CommandDebug(trajectory=traj, sample=samples[best].copy(),
                                          info={"cost": float(totals[best]),
                                                "valid": float(valid.sum())}))
