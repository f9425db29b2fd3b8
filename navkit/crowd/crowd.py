"""The crowd: pedestrian state, waypoint routes and one motion step."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navkit.crowd.behaviours import (
    SCARED,
    BehaviourParams,
    pack_behaviour_params,
    react_to_robot,
)
from navkit.crowd.orca_crowd import OrcaCrowdParams, orca_velocities, pack_orca_params
from navkit.crowd.social_force import SocialForceParams, integrate, pack_params, social_forces
from navkit.crowd.spawning import CrowdLayout
from navkit.crowd.walls import constrain_pedestrians
from navkit.world.static_index import StaticIndex

WAYPOINT_RADIUS = 0.6  # [m] a waypoint counts as reached within this distance


@njit(cache=True)
def route_velocities(pos, speed, route, waypoint, waypoints, route_start, route_len, reach):
    """Velocity (N, 2) towards each pedestrian's next waypoint at its desired speed [m/s].

    Advances ``waypoint`` in place (looping) when the current one is within ``reach`` [m].
    """
    n = pos.shape[0]
    out = np.zeros((n, 2))
    for i in range(n):
        r = route[i]
        k = waypoint[i]
        wx = waypoints[route_start[r] + k, 0]
        wy = waypoints[route_start[r] + k, 1]
        if math.hypot(wx - pos[i, 0], wy - pos[i, 1]) < reach:
            k = (k + 1) % route_len[r]
            waypoint[i] = k
            wx = waypoints[route_start[r] + k, 0]
            wy = waypoints[route_start[r] + k, 1]
        dx = wx - pos[i, 0]
        dy = wy - pos[i, 1]
        d = math.hypot(dx, dy)
        if d > 1e-9:
            out[i, 0] = speed[i] * dx / d
            out[i, 1] = speed[i] * dy / d
    return out


class Crowd:
    """Pedestrians moved by the social force model (``model="social_force"``) or by ORCA
    (``model="orca"``), reacting to the robot.

    ``ids`` are stable pedestrian identities 0..N-1 for tracking ground truth.
    """

    def __init__(self, layout: CrowdLayout, static_index: StaticIndex, radius: float,
                 robot_force: float, robot_radius: float, model: str = "social_force",
                 params: SocialForceParams | None = None,
                 behaviour_params: BehaviourParams | None = None,
                 orca_params: OrcaCrowdParams | None = None):
        if model not in ("social_force", "orca"):
            raise ValueError(f"crowd.model: unknown crowd model {model!r}; "
                             "expected 'social_force' or 'orca'")
        self.model = model
        self.robot_radius = float(robot_radius)
        self._opacked = pack_orca_params(orca_params or OrcaCrowdParams())
        self.layout = layout
        self._index = static_index.arrays()
        self.radius = float(radius)
        self.robot_force = float(robot_force)
        self.params = params or SocialForceParams()
        self._packed = pack_params(self.params)
        self._bpacked = pack_behaviour_params(behaviour_params or BehaviourParams())
        n = layout.positions.shape[0]
        self.ids = np.arange(n, dtype=np.int64)
        self.positions = layout.positions.copy()
        self.velocities = np.zeros((n, 2))
        self.waypoint = layout.waypoint.copy()
        self.state = np.zeros(n, dtype=np.int64)
        self.timer = np.zeros(n)
        self.max_speed = layout.desired_speed * self.params.max_speed_factor

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    def step(self, robot_pos: np.ndarray, robot_vel: np.ndarray, robot_visible: bool,
             rng: np.random.Generator, dt: float) -> None:
        """Advance every pedestrian by ``dt`` [s]."""
        if len(self) == 0:
            return
        lay = self.layout
        route_vel = route_velocities(self.positions, lay.desired_speed, lay.route, self.waypoint,
                                     lay.waypoints, lay.route_start, lay.route_len,
                                     WAYPOINT_RADIUS)
        draws = rng.random((len(self), 2))
        desired, weight, scale = react_to_robot(
            self.positions, self.velocities, route_vel, lay.behaviour, self.state, self.timer,
            robot_pos, robot_visible, self.robot_force, draws, dt, self._bpacked)
        noise = rng.standard_normal((len(self), 2))
        if self.model == "orca":
            new_vel, clearance = orca_velocities(
                self.positions, self.velocities, desired, weight, lay.behaviour == SCARED,
                robot_pos, robot_vel, self.robot_radius, self.radius, self.max_speed, dt,
                *self._index, self._opacked)
            new_pos = self.positions + new_vel * dt
        else:
            acc, clearance = social_forces(self.positions, self.velocities, desired, lay.group,
                                           weight, scale, robot_pos, robot_vel,
                                           self.robot_radius, self.radius,
                                           *self._index, noise, self._packed)
            new_pos, new_vel = integrate(self.positions, self.velocities, acc, self.max_speed,
                                         dt)
        safe = constrain_pedestrians(self.positions, new_pos, clearance, self.radius,
                                     *self._index)
        # a pedestrian stopped by a wall keeps only the velocity it could realise
        blocked = np.any(safe != new_pos, axis=1)
        if blocked.any():
            new_vel[blocked] = (safe[blocked] - self.positions[blocked]) / dt
        self.positions = safe
        self.velocities = new_vel
