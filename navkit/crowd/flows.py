"""One-way flows during a simulation: pedestrians enter at a source and leave at a sink.

A one-way group (``walk: one_way`` with a ``flow``) owns a pool of pedestrian slots, its share
of the crowd size (:class:`~navkit.crowd.spawning.FlowPlan`). Each step, before the crowd
moves, :meth:`FlowRunner.depart` takes out the pedestrians on their last leg that have come
within the waypoint radius of the route's last waypoint or into the ``sink``, and
:meth:`FlowRunner.arrive` brings in the arrivals that are due:

- ``poisson``: arrivals at exponentially distributed gaps of mean 1/rate (a Poisson process,
  as Vadere's Poisson sources);
- ``regular``: one every 1/rate seconds after a uniformly random first one (as JuPedSim's
  sources);
- ``keep``: one whenever the pool has a free slot (PEDSIM's birth and death waypoints: an
  agent that reaches its death waypoint starts over at its birth waypoint).

An arrival is a social group of ``group_size`` pedestrians, cut to the pool's free slots. It
enters when every member finds a free place at the source (the ``source`` area, or up to
:data:`~navkit.scenario.FLOW_SOURCE_SPREAD` from the route's first waypoint along x and y) in
:data:`ENTRY_ATTEMPTS` draws:
clear of the geometry by 0.05 m, of the pedestrians in the world by 0.05 m, of the robot by
:data:`ROBOT_MARGIN`, with the route's second waypoint in straight sight. Otherwise it waits
(and the arrivals due after it queue) until a later step, so a full pool or a blocked source
delays arrivals without losing them. An entering pedestrian gets a new id, never used before,
a desired speed and behaviour drawn as at the start, and walks at its desired speed towards
the route's second waypoint.

A pedestrian not in the world is inactive (:attr:`~navkit.crowd.crowd.Crowd.active` False, a
NaN position, zero velocity): the crowd steps only the active ones, and the simulation hands
only them to the contacts, the lidar and the snapshot that the detector, the trackers, the
metrics and the drawings read. Every draw comes from the generator given (the simulation's
``crowd-flow`` stream), so a seed fixes the arrivals.

Units: metres, seconds.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from navkit.crowd.spawning import FlowPlan
from navkit.geometry import segment_blocked
from navkit.scenario import FLOW_SOURCE_SPREAD

if TYPE_CHECKING:
    from navkit.crowd.crowd import Crowd

#: places drawn per member and step before an arrival waits for the next step
ENTRY_ATTEMPTS = 20
#: an entering pedestrian keeps at least this gap to the robot's disc [m]
ROBOT_MARGIN = 0.3


class FlowRunner:
    """The arrivals and departures of one one-way group (see the module docstring)."""

    def __init__(self, plan: FlowPlan, rng: np.random.Generator):
        flow = plan.group.flow
        if flow is None:
            raise ValueError(f"crowd group {plan.group.name!r} has no flow")
        self.plan = plan
        self.flow = flow
        self.rng = rng
        self.time = 0.0  # [s] since the start
        self.waiting = 0  # arrivals due that have not entered yet
        self._size = 0  # the first waiting arrival's social group size (0: not drawn yet)
        self._next = math.inf if flow.arrivals == "keep" else self._gap(first=True)

    def _gap(self, first: bool = False) -> float:
        """The time to the next arrival [s]."""
        rate = float(self.flow.rate or 0.0)
        if self.flow.arrivals == "poisson":
            return float(self.rng.exponential(1.0 / rate))
        return (float(self.rng.uniform()) if first else 1.0) / rate

    def depart(self, crowd: Crowd, reach: float) -> None:
        """Take out the group's pedestrians that are on their last leg and within ``reach``
        [m] of the route's last waypoint, or inside the sink."""
        slots = self.plan.slots
        on = slots[crowd.active[slots]]
        if on.size == 0:
            return
        lay = crowd.layout
        routes = crowd.route[on]
        last = lay.route_len[routes] - 1
        final = crowd.waypoint[on] == last
        end = lay.waypoints[lay.route_start[routes] + last]
        pos = crowd.positions[on]
        there = np.hypot(pos[:, 0] - end[:, 0], pos[:, 1] - end[:, 1]) < reach
        if self.flow.sink is not None:
            x0, y0, x1, y1 = self.flow.sink.rect
            there |= ((pos[:, 0] >= x0) & (pos[:, 0] <= x1) & (pos[:, 1] >= y0)
                      & (pos[:, 1] <= y1))
        crowd.deactivate(on[final & there])

    def arrive(self, crowd: Crowd, robot_pos: np.ndarray, dt: float) -> None:
        """Advance the clock by ``dt`` [s] and let in the arrivals due that find room."""
        self.time += dt
        while self._next <= self.time:
            self.waiting += 1
            self._next += self._gap()
        keep = self.flow.arrivals == "keep"
        slots = self.plan.slots
        while keep or self.waiting > 0:
            free = slots[~crowd.active[slots]]
            if free.size == 0:
                return
            if self._size == 0:
                lo, hi = self.plan.group.group_size
                self._size = int(self.rng.integers(lo, hi + 1))
            if not self._enter(crowd, free[:self._size], robot_pos):
                return
            self._size = 0
            if not keep:
                self.waiting -= 1

    def _enter(self, crowd: Crowd, members: np.ndarray, robot_pos: np.ndarray) -> bool:
        """Place one arrival (``members``, pool slots) at the source; False when it must wait."""
        g = self.plan.group
        rng = self.rng
        rid = int(rng.choice(self.plan.routes))
        lay = crowd.layout
        first = lay.waypoints[lay.route_start[rid]]
        second = lay.waypoints[lay.route_start[rid] + 1]
        s = g.speed
        v0 = float(np.clip(rng.normal(s.mean, s.std), s.min, s.max))
        others = crowd.positions[crowd.active]
        places: list[np.ndarray] = []
        for m in range(len(members)):
            near = np.vstack([others, *places]) if places else others
            p = self._place(first, second, m, near, robot_pos, crowd.radius,
                            crowd.robot_radius)
            if p is None:
                return False
            places.append(p[None])
        social = crowd.new_social_group() if len(members) > 1 else -1
        for i, p in zip(members.tolist(), places, strict=True):
            behaviour = int(rng.choice(4, p=g.behaviours.weights()))
            heading = second - p[0]
            vel = v0 * heading / max(float(np.hypot(*heading)), 1e-9)
            crowd.activate(i, p[0], vel, v0, rid, 1, social, behaviour)
        return True

    def _place(self, first: np.ndarray, second: np.ndarray, member: int, others: np.ndarray,
               robot_pos: np.ndarray, radius: float, robot_radius: float) -> np.ndarray | None:
        """A free place at the source for the arrival's ``member``-th pedestrian, or None."""
        rng = self.rng
        smap = self.plan.static_map
        source = self.flow.source
        for _ in range(ENTRY_ATTEMPTS):
            if source is None:
                # a social group's n-th member up to 0.6 n m farther, as at the start
                spread = FLOW_SOURCE_SPREAD + 0.6 * member
                p = first + rng.uniform(-spread, spread, size=2)
            else:
                x0, y0, x1, y1 = source.rect
                p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if smap.clearance(p[None])[0] <= radius + 0.05:
                continue
            if segment_blocked(p[0], p[1], second[0], second[1], smap.segments,
                               smap.circles):
                continue
            if math.hypot(p[0] - robot_pos[0], p[1] - robot_pos[1]) < (
                    radius + robot_radius + ROBOT_MARGIN):
                continue
            if len(others) and np.min(np.hypot(*(others - p).T)) < 2.0 * radius + 0.05:
                continue
            return p
        return None


__all__ = ["ENTRY_ATTEMPTS", "ROBOT_MARGIN", "FlowRunner"]
