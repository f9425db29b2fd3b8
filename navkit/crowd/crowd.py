"""The crowd: pedestrian state, waypoint routes and one motion step.

With one-way flows (:mod:`navkit.crowd.flows`) the arrays keep their size, the crowd size,
and :attr:`Crowd.active` marks the pedestrians in the world: only they are moved, seen by
each other and handed on by :meth:`Crowd.present`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navkit.crowd.behaviours import (
    SCARED,
    WALK,
    BehaviourParams,
    pack_behaviour_params,
    react_to_robot,
)
from navkit.crowd.flows import FlowRunner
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

    ``ids`` are pedestrian identities for tracking ground truth: 0..N-1 at the start, and a
    new one for each pedestrian a flow lets in. ``active`` is None without flows (everyone is
    in the world), else (N,) bool; ``flow_rng`` draws the arrivals (needed with flows).
    """

    def __init__(self, layout: CrowdLayout, static_index: StaticIndex, radius: float,
                 robot_force: float, robot_radius: float, model: str = "social_force",
                 params: SocialForceParams | None = None,
                 behaviour_params: BehaviourParams | None = None,
                 orca_params: OrcaCrowdParams | None = None,
                 flow_rng: np.random.Generator | None = None):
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
        self.desired_speed = layout.desired_speed.copy()
        self.route = layout.route.copy()
        self.group = layout.group.copy()
        self.behaviour = layout.behaviour.copy()
        self.max_speed = layout.desired_speed * self.params.max_speed_factor
        self.active = None if layout.active is None else layout.active.copy()
        if layout.flows and flow_rng is None:
            raise ValueError("a crowd with one-way flows needs flow_rng for its arrivals")
        self.flows = [FlowRunner(plan, flow_rng) for plan in layout.flows]
        self._next_id = n
        self._next_social = int(layout.group.max()) + 1 if n else 0

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    def present(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (M, 2) [m], velocities (M, 2) [m/s] and ids (M,) of the pedestrians in
        the world (without flows, the crowd's own arrays)."""
        if self.active is None:
            return self.positions, self.velocities, self.ids
        return self.positions[self.active], self.velocities[self.active], self.ids[self.active]

    def activate(self, i: int, position: np.ndarray, velocity: np.ndarray, speed: float,
                 route: int, waypoint: int, group: int, behaviour: int) -> None:
        """Let pedestrian slot ``i`` into the world under a new id: at ``position`` [m] with
        ``velocity`` [m/s] and desired ``speed`` [m/s], walking ``route`` towards its
        ``waypoint``, in social ``group`` (-1: alone) with ``behaviour``."""
        assert self.active is not None and not self.active[i]
        self.active[i] = True
        self.ids[i] = self._next_id
        self._next_id += 1
        self.positions[i] = position
        self.velocities[i] = velocity
        self.desired_speed[i] = speed
        self.max_speed[i] = speed * self.params.max_speed_factor
        self.route[i] = route
        self.waypoint[i] = waypoint
        self.group[i] = group
        self.behaviour[i] = behaviour
        self.state[i] = WALK
        self.timer[i] = 0.0

    def deactivate(self, slots: np.ndarray) -> None:
        """Take pedestrian ``slots`` out of the world (NaN position, at rest)."""
        assert self.active is not None
        self.active[slots] = False
        self.positions[slots] = np.nan
        self.velocities[slots] = 0.0

    def new_social_group(self) -> int:
        """A social group id not used before."""
        self._next_social += 1
        return self._next_social - 1

    def step(self, robot_pos: np.ndarray, robot_vel: np.ndarray, robot_visible: bool,
             rng: np.random.Generator, dt: float) -> None:
        """Advance every pedestrian in the world by ``dt`` [s]; with flows, first take out
        those at their sinks and let in the arrivals that are due."""
        sel: slice | np.ndarray = slice(None)
        if self.active is not None:
            for flow in self.flows:
                flow.depart(self, WAYPOINT_RADIUS)
            for flow in self.flows:
                flow.arrive(self, robot_pos, dt)
            sel = np.flatnonzero(self.active)
        pos = self.positions[sel]
        n = pos.shape[0]
        if n == 0:
            return
        vel = self.velocities[sel]
        waypoint = self.waypoint[sel]
        state = self.state[sel]
        timer = self.timer[sel]
        behaviour = self.behaviour[sel]
        max_speed = self.max_speed[sel]
        lay = self.layout
        route_vel = route_velocities(pos, self.desired_speed[sel], self.route[sel], waypoint,
                                     lay.waypoints, lay.route_start, lay.route_len,
                                     WAYPOINT_RADIUS)
        draws = rng.random((n, 2))
        desired, weight, scale = react_to_robot(
            pos, vel, route_vel, behaviour, state, timer, robot_pos, robot_visible,
            self.robot_force, draws, dt, self._bpacked)
        noise = rng.standard_normal((n, 2))
        if self.model == "orca":
            new_vel, clearance = orca_velocities(
                pos, vel, desired, weight, behaviour == SCARED, robot_pos, robot_vel,
                self.robot_radius, self.radius, max_speed, dt, *self._index, self._opacked)
            new_pos = pos + new_vel * dt
        else:
            acc, clearance = social_forces(pos, vel, desired, self.group[sel], weight, scale,
                                           robot_pos, robot_vel, self.robot_radius,
                                           self.radius, *self._index, noise, self._packed)
            new_pos, new_vel = integrate(pos, vel, acc, max_speed, dt)
        safe = constrain_pedestrians(pos, new_pos, clearance, self.radius, *self._index)
        # a pedestrian stopped by a wall keeps only the velocity it could realise
        blocked = np.any(safe != new_pos, axis=1)
        if blocked.any():
            new_vel[blocked] = (safe[blocked] - pos[blocked]) / dt
        if isinstance(sel, slice):  # everyone walks: the views above were updated in place
            self.positions = safe
            self.velocities = new_vel
            return
        self.positions[sel] = safe
        self.velocities[sel] = new_vel
        self.waypoint[sel] = waypoint
        self.state[sel] = state
        self.timer[sel] = timer
