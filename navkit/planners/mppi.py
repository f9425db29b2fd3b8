"""Model predictive path integral control (Williams, Aldrich & Theodorou 2017) as ROS 2
Navigation's MPPI controller (Macenski et al.) ships it.

G. Williams, A. Aldrich and E. A. Theodorou, "Model predictive path integral control: from
theory to applications", Journal of Guidance, Control, and Dynamics 40(2), 2017; the critics
and their defaults follow nav2's ``mppi_controller`` (S. Macenski, A. Budyakov et al.).

Each decision, robot frame, T = horizon / model_dt steps:

1. The control sequence U (T, 2) of (v, w) is the previous one shifted by the control period
   (linear interpolation, the last control held; zeros at the first decision).
2. ``batch_size`` sequences ``U + eps``, eps ~ N(0, diag(vx_std^2, wz_std^2)) per step, are
   clipped to the velocity limits and then, step by step, to what the acceleration limits
   reach from the previous control (from the current twist at the first), and rolled out
   through the unicycle model (midpoint rule) from (0, 0, 0).
3. Each rollout is scored by critics:

   - obstacles (scan): the clearance c to the nearest scan return (a Euclidean distance field
     on a grid of ``resolution`` around the robot, returns near a track left to the track) minus
     the robot radius; c < 0 is a collision, ``collision_cost`` and the rest of the rollout is
     not scored; else ``critical_weight * sum max(0, collision_margin_distance - c)`` +
     ``repulsion_weight * mean max(0, inflation_radius - c)`` (nav2 ObstaclesCritic);
   - pedestrians: the tracks within reach, predicted at constant velocity, discs of the
     pedestrian radius grown by ``covariance_sigma`` standard deviations plus the safety
     margin: ``pedestrian_weight * sum max(0, -c)`` (soft, a prediction is not a wall) +
     ``pedestrian_repulsion_weight * mean max(0, pedestrian_inflation - c)``;
   - path follow: ``path_follow_weight * |p_T - s|``, s the sub-goal (the point ahead on the
     global path; nav2 PathFollowCritic);
   - path align: ``path_align_weight`` times the mean distance of every ``path_point_step``-th
     rollout point to the local path (nav2 PathAlignCritic);
   - path angle: when the sub-goal is more than ``max_angle_to_furthest`` off the heading,
     ``path_angle_weight`` times the mean |heading error| towards it (nav2 PathAngleCritic);
   - goal: within ``goal_threshold`` of the goal the three path critics are replaced by
     ``goal_weight`` times the mean distance to the goal (nav2 GoalCritic);
   - smoothness: ``smoothness_weight * sum ((dv / a_v)^2 + (dw / a_w)^2)`` [1/s^2 scaled].

   plus the control cost of the path-integral update ``gamma sum_t U_t . Sigma^-1 eps_t``.
4. Softmax update: weights ``exp(-(S_b - min S) / temperature)``, normalised; U becomes the
   weighted mean of the clipped sequences (``iteration_count`` times, fresh noise each time).
   The command is U's first control.

A fallback replaces the answer when every rollout hits a scan return (brake at the
acceleration limit, stop turning; ``debug.fallback = "no collision-free rollout"``) and the
warm start is dropped. Departures from nav2: no Savitzky-Golay smoothing of U (the smoothness
critic instead); the scan distance field replaces the inflated costmap; pedestrians are a
critic of their own (nav2 sees them only as costmap obstacles).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation, RobotSpec
from navkit.planners.base import Planner
from navkit.planners.common import (
    CrowdParams,
    nearby_tracks,
    obstacle_points,
    pedestrian_radii,
    reachable_tracks,
)
from navkit.planners.dwa import local_plan
from navkit.planners.mpc import rollout

#: weights passed to :func:`score_rollouts`, in this order
CRITICS = ("collision_cost", "collision_margin_distance", "critical_weight", "repulsion_weight",
           "inflation_radius", "pedestrian_weight", "pedestrian_repulsion_weight",
           "pedestrian_inflation", "path_follow_weight", "path_align_weight", "path_angle_weight",
           "goal_weight", "smoothness_weight")


def distance_field(points: np.ndarray, half: float, resolution: float) -> np.ndarray:
    """Distance [m] from each cell centre of the square grid |x|, |y| <= ``half`` [m] (row i
    covers y, column j x, cell (0, 0) at (-half, -half)) to the nearest obstacle point (M, 2)
    [m] on the grid (exact Euclidean distance transform; ``inf`` everywhere without one).
    Points off the grid are ignored: the planner's grid reaches farther than a rollout plus
    the radius and inflation, so they cannot change a cost."""
    from scipy.ndimage import distance_transform_edt

    n = max(int(math.ceil(2.0 * half / resolution)), 1)
    if points.shape[0] == 0:
        return np.full((n, n), np.inf)
    ij = np.floor((points[:, ::-1] + half) / resolution).astype(np.int64)
    ok = ((ij >= 0) & (ij < n)).all(axis=1)
    if not ok.any():
        return np.full((n, n), np.inf)
    free = np.ones((n, n), dtype=bool)
    free[ij[ok, 0], ij[ok, 1]] = False
    return distance_transform_edt(free) * resolution


@njit(cache=True)
def score_rollouts(u: np.ndarray, noise: np.ndarray, twist: np.ndarray, limits: np.ndarray,
                   h: float, field: np.ndarray, half: float, resolution: float, radius: float,
                   ped_pos: np.ndarray, ped_vel: np.ndarray, ped_rad: np.ndarray,
                   subgoal: np.ndarray, goal: np.ndarray, near_goal: bool, path: np.ndarray,
                   path_step: int, turn_to_path: bool, weights: np.ndarray, gamma: float,
                   inv_var: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clipped control sequences (B, T, 2), costs (B,) and collision flags (B,) of the
    rollouts of ``u`` (T, 2) + ``noise`` (B, T, 2) (module docstring). ``limits``: v_min,
    v_max, w_max, a_v h, a_w h; ``weights``: the critics in the order of :data:`CRITICS`."""
    (collision_cost, margin, critical_w, repulsion_w, inflation, ped_w, ped_rep_w, ped_infl,
     follow_w, align_w, angle_w, goal_w, smooth_w) = (
        weights[0], weights[1], weights[2], weights[3], weights[4], weights[5], weights[6],
        weights[7], weights[8], weights[9], weights[10], weights[11], weights[12])
    v_min, v_max, w_max, dv, dw = limits[0], limits[1], limits[2], limits[3], limits[4]
    b_count, t_count = noise.shape[0], noise.shape[1]
    n = field.shape[0]
    out = np.empty((b_count, t_count, 2))
    costs = np.zeros(b_count)
    hit = np.zeros(b_count, dtype=np.bool_)
    for b in range(b_count):
        pv, pw = twist[0], twist[1]
        x = y = th = 0.0
        critical = repulsion = ped_cost = ped_rep = smooth = control = 0.0
        align = goal_sum = angle_sum = 0.0
        align_n = 0
        collided = False
        for t in range(t_count):
            v = min(max(u[t, 0] + noise[b, t, 0], v_min), v_max)
            w = min(max(u[t, 1] + noise[b, t, 1], -w_max), w_max)
            v = min(max(v, pv - dv), pv + dv)
            w = min(max(w, pw - dw), pw + dw)
            out[b, t, 0] = v
            out[b, t, 1] = w
            control += gamma * (u[t, 0] * (v - u[t, 0]) * inv_var[0]
                                + u[t, 1] * (w - u[t, 1]) * inv_var[1])
            smooth += ((v - pv) / dv) ** 2 + ((w - pw) / dw) ** 2
            pv, pw = v, w
            if collided:
                continue
            phi = th + 0.5 * h * w
            x += h * v * math.cos(phi)
            y += h * v * math.sin(phi)
            th += h * w
            # static obstacles from the distance field
            i = int(math.floor((y + half) / resolution))
            j = int(math.floor((x + half) / resolution))
            d = field[i, j] if 0 <= i < n and 0 <= j < n else math.inf
            c = d - radius
            if c < 0.0:
                collided = True
                continue
            if c < margin:
                critical += margin - c
            if c < inflation:
                repulsion += inflation - c
            # pedestrians at constant velocity
            tk = h * (t + 1)
            for k in range(ped_pos.shape[0]):
                ox = ped_pos[k, 0] + tk * ped_vel[k, 0] - x
                oy = ped_pos[k, 1] + tk * ped_vel[k, 1] - y
                cp = math.sqrt(ox * ox + oy * oy) - ped_rad[k]
                if cp < 0.0:
                    ped_cost -= cp
                if cp < ped_infl:
                    ped_rep += ped_infl - cp
            if near_goal:
                goal_sum += math.hypot(x - goal[0], y - goal[1])
            else:
                if turn_to_path:
                    err = math.atan2(subgoal[1] - y, subgoal[0] - x) - th
                    angle_sum += abs(math.atan2(math.sin(err), math.cos(err)))
                if path.shape[0] > 0 and (t + 1) % path_step == 0:
                    best = math.inf
                    for k in range(path.shape[0]):
                        dd = (path[k, 0] - x) ** 2 + (path[k, 1] - y) ** 2
                        if dd < best:
                            best = dd
                    align += math.sqrt(best)
                    align_n += 1
        total = critical_w * critical + repulsion_w * repulsion / t_count
        total += ped_w * ped_cost + ped_rep_w * ped_rep / t_count
        total += smooth_w * smooth + control
        if near_goal:
            total += goal_w * goal_sum / t_count
        else:
            total += follow_w * math.hypot(x - subgoal[0], y - subgoal[1])
            if align_n > 0:
                total += align_w * align / align_n
            if turn_to_path:
                total += angle_w * angle_sum / t_count
        if collided:
            total += collision_cost
            hit[b] = True
        costs[b] = total
    return out, costs, hit


def softmax_weights(costs: np.ndarray, temperature: float) -> np.ndarray:
    """Normalised ``exp(-(S - min S) / temperature)`` (B,) of the costs (B,)."""
    w = np.exp(-(costs - costs.min()) / temperature)
    return w / w.sum()


def shift_sequence(u: np.ndarray, dt: float, h: float) -> np.ndarray:
    """The sequence ``u`` (T, 2) at steps ``h`` [s] advanced by ``dt`` [s]: linear
    interpolation, the last control held."""
    t = h * np.arange(u.shape[0])
    return np.stack([np.interp(t + dt, t, u[:, c]) for c in range(2)], axis=1)


class MPPIPlanner(Planner, name="mppi",
                  paper="Williams, Aldrich & Theodorou, Model predictive path integral control, "
                        "JGCD 2017 (as the ROS 2 Navigation MPPI controller, Macenski et al.)"):
    """MPPI: noised (v, w) sequences rolled out, scored by critics and softmax-averaged.

    ROS 2 Navigation's MPPI controller; see the module docstring.
    """

    class Params(CrowdParams):
        batch_size: int = Field(1000, ge=1, le=100000, description="sampled control "
                                "sequences per iteration (nav2: 1000) [-]")
        horizon: float = Field(2.0, gt=0, description="prediction horizon (nav2: 56 x 0.05 s "
                               "= 2.8 s) [s]")
        model_dt: float = Field(0.1, gt=0, description="step of the rollouts (nav2: 0.05) [s]")
        iteration_count: int = Field(1, ge=1, le=20, description="sampling iterations per "
                                     "decision (nav2: 1) [-]")
        temperature: float = Field(0.3, gt=0, description="softmax temperature lambda (nav2: "
                                   "0.3) [-]")
        gamma: float = Field(0.015, ge=0, description="weight of the control cost of the "
                             "path-integral update (nav2: 0.015) [-]")
        vx_std: float = Field(0.3, gt=0, description="standard deviation of the speed noise "
                              "(nav2: 0.2; 0.3 explores the crowd better) [m/s]")
        wz_std: float = Field(0.8, gt=0, description="standard deviation of the turn-rate noise "
                              "(nav2: 0.4; 0.8 explores the crowd better) [rad/s]")
        collision_cost: float = Field(10000.0, ge=0, description="cost of a rollout that hits "
                                      "a scan return (nav2: 10000) [-]")
        collision_margin_distance: float = Field(0.1, ge=0, description="clearances below this "
                                                 "are critical (nav2: 0.1) [m]")
        critical_weight: float = Field(20.0, ge=0, description="weight of the critical "
                                       "clearance (nav2: 20) [1/m]")
        repulsion_weight: float = Field(1.5, ge=0, description="weight of the mean repulsion "
                                        "(nav2: 1.5) [1/m]")
        inflation_radius: float = Field(0.5, ge=0, description="clearance below which a scan "
                                        "return repels (nav2 costmap: 0.55) [m]")
        pedestrian_weight: float = Field(50.0, ge=0, description="weight of the summed overlap "
                                         "with predicted pedestrian discs [1/m]")
        pedestrian_repulsion_weight: float = Field(10.0, ge=0, description="weight of the mean "
                                                   "repulsion of pedestrians [1/m]")
        pedestrian_inflation: float = Field(1.0, ge=0, description="clearance to a predicted "
                                            "pedestrian disc below which it repels [m]")
        covariance_sigma: float = Field(1.0, ge=0, description="a pedestrian's radius grows by "
                                        "this many standard deviations of its position "
                                        "uncertainty [-]")
        path_follow_weight: float = Field(5.0, ge=0, description="weight of the end point's "
                                          "distance to the sub-goal (nav2: 5) [1/m]")
        path_align_weight: float = Field(2.0, ge=0, description="weight of the mean distance "
                                         "to the local path (nav2: 14, with its costmap-"
                                         "occupancy gate) [1/m]")
        path_point_step: int = Field(2, ge=1, description="every this many rollout points is "
                                     "scored by the path-align critic (nav2: 4 at 0.05 s) [-]")
        path_angle_weight: float = Field(2.0, ge=0, description="weight of the mean heading "
                                         "error towards the sub-goal (nav2: 2) [1/rad]")
        max_angle_to_furthest: float = Field(0.785, ge=0, description="the path-angle critic "
                                             "acts while the sub-goal is more than this off the "
                                             "heading (nav2: 0.785) [rad]")
        goal_weight: float = Field(5.0, ge=0, description="weight of the mean distance to the "
                                   "goal near it (nav2: 5) [1/m]")
        goal_threshold: float = Field(1.4, ge=0, description="the goal critic replaces the "
                                      "path critics within this distance (nav2: 1.4) [m]")
        smoothness_weight: float = Field(0.1, ge=0, description="weight of the squared control "
                                         "changes, each over its largest step a h [-]")
        resolution: float = Field(0.05, gt=0, description="cell of the scan distance field [m]")
        scan_sectors: int = Field(360, ge=1, le=3600, description="the scan is reduced to its "
                                  "nearest return in each of this many sectors [-]")

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        p = self.params
        self.n_ = max(1, int(round(p.horizon / p.model_dt)))
        self.times_ = p.model_dt * np.arange(1, self.n_ + 1)
        self.u_ = np.zeros((self.n_, 2))
        self.weights_ = np.array([getattr(p, k) for k in CRITICS], dtype=float)

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        h = p.model_dt
        speed = max(abs(robot.v_min), robot.v_max)
        reach = speed * p.horizon + robot.radius + max(p.inflation_radius,
                                                       p.collision_margin_distance)
        half = reach + p.resolution
        near = nearby_tracks(obs.tracks, p.neighbor_range)
        excl = p.pedestrian_radius + p.safety_margin
        points = obstacle_points(obs.scan, min(p.obstacle_range, math.sqrt(2.0) * half),
                                 p.scan_sectors, exclude=obs.tracks.positions[near],
                                 exclude_radius=excl)
        field = distance_field(points, half, p.resolution)
        radii = pedestrian_radii(obs.tracks, near, p.pedestrian_radius, p.covariance_sigma) \
            + robot.radius + p.safety_margin
        pos = obs.tracks.positions[near]
        vel = obs.tracks.velocities[near]
        keep = reachable_tracks(pos, vel, radii, speed, self.times_, p.pedestrian_inflation)
        pos, vel, radii = (np.ascontiguousarray(a[keep], dtype=float) for a in (pos, vel, radii))
        path = local_plan(np.ascontiguousarray(obs.path, dtype=float), half, 0.1)
        subgoal = np.array(obs.subgoal, dtype=float)
        goal = np.array(obs.goal, dtype=float)
        near_goal = math.hypot(goal[0], goal[1]) < p.goal_threshold
        turn = abs(math.atan2(subgoal[1], subgoal[0])) > p.max_angle_to_furthest
        twist = np.array(robot.clip(float(obs.twist[0]), float(obs.twist[1])))
        limits = np.array([robot.v_min, robot.v_max, robot.w_max, robot.acc_v * h,
                           robot.acc_w * h])
        std = np.array([p.vx_std, p.wz_std])
        inv_var = 1.0 / std ** 2
        u = shift_sequence(self.u_, float(obs.dt), h)
        for _ in range(p.iteration_count):
            noise = self.rng_.standard_normal((p.batch_size, self.n_, 2)) * std
            controls, costs, hit = score_rollouts(
                u, noise, twist, limits, h, field, half, p.resolution, robot.radius, pos, vel,
                radii, subgoal, goal, near_goal, path, p.path_point_step, turn, self.weights_,
                p.gamma, inv_var)
            weights = softmax_weights(costs, p.temperature)
            u = np.tensordot(weights, controls, axes=1)
        info = {"cost_min": float(costs.min()), "collision_free": float((~hit).sum()),
                "pedestrians": float(len(radii))}
        if hit.all() or not np.all(np.isfinite(u)):
            self.u_ = np.zeros((self.n_, 2))
            dt = max(float(obs.dt), 1e-3)
            v, w = robot.clip(float(twist[0]) - robot.acc_v * dt, 0.0)
            reason = "no collision-free rollout" if hit.all() else "non-finite control"
            return Command(v, w, CommandDebug(fallback=reason, info=info))
        self.u_ = u
        v, w = robot.clip(float(u[0, 0]), float(u[0, 1]))
        return Command(v, w, CommandDebug(trajectory=rollout(u, h)[:, :2], sample=u[0].copy(),
                                          info=info))
