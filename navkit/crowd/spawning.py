"""Placing a crowd: group sizes, routes, start positions and desired speeds.

A ``back_and_forth`` route is stored as the loop that walks it (first to last waypoint and
back through the inner ones), so the motion models see loops only. A one-way group's share of
the crowd size is its pool (:class:`FlowPlan`): its prefilled pedestrians are placed here,
uniformly along the length of their routes, and :mod:`navkit.crowd.flows` brings the rest
in during the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navkit.geometry import segment_blocked
from navkit.scenario import CrowdConfig, PedestrianGroup, split_counts
from navkit.world.static_map import StaticMap


@dataclass(frozen=True)
class FlowPlan:
    """What the arrivals of one one-way group need: the group (speed, behaviours, social
    group size and its ``flow``), the pedestrian indices of its pool (``slots``), its route
    indices and the static map it enters."""

    group: PedestrianGroup
    slots: np.ndarray  # (P,) pedestrian indices
    routes: np.ndarray  # (R,) route indices
    static_map: StaticMap


@dataclass
class CrowdLayout:
    """Initial crowd state. Routes are stored flat: route r's waypoints are
    ``waypoints[route_start[r] : route_start[r] + route_len[r]]``.

    With one-way flows, ``active`` marks the pedestrians in the world at the start (the
    others wait in their group's pool, with NaN positions) and ``flows`` holds one
    :class:`FlowPlan` per one-way group; without, ``active`` is None (everyone walks)."""

    positions: np.ndarray  # (N, 2) [m]
    desired_speed: np.ndarray  # (N,) [m/s]
    route: np.ndarray  # (N,) route index
    waypoint: np.ndarray  # (N,) index of the next waypoint within the route
    group: np.ndarray  # (N,) social group id, -1 when alone
    behaviour: np.ndarray  # (N,) behaviour code (navkit.crowd.behaviours)
    waypoints: np.ndarray  # (W, 2)
    route_start: np.ndarray  # (R,)
    route_len: np.ndarray  # (R,)
    active: np.ndarray | None = None  # (N,) bool
    flows: tuple[FlowPlan, ...] = ()


def spawn_crowd(config: CrowdConfig, n_peds: int, static_map: StaticMap,
                keep_clear: np.ndarray, rng: np.random.Generator) -> CrowdLayout:
    """Place ``n_peds`` pedestrians along their groups' routes (or in spawn regions).

    ``n_peds`` is shared out by the groups' weights; a one-way group's share is its pool, of
    which the prefilled part is placed (:func:`prefill_count`). ``keep_clear`` (2,) is a point
    (the robot's start) that no pedestrian starts within 1.5 m of. Raises ValueError when
    there are pedestrians but no groups, or no free place is found.
    """
    r = config.radius
    wps: list[np.ndarray] = []
    route_start: list[int] = []
    route_len: list[int] = []
    group_routes: list[list[int]] = []
    for g in config.groups:
        ids = []
        for route in g.routes:
            if g.walk == "back_and_forth":
                route = route + route[-2:0:-1]
            route_start.append(sum(len(x) for x in wps))
            route_len.append(len(route))
            wps.append(np.asarray(route, dtype=float))
            ids.append(len(route_start) - 1)
        group_routes.append(ids)
    if n_peds > 0 and not config.groups:
        raise ValueError("crowd.groups: the scenario has no pedestrian groups to place "
                         f"{n_peds} pedestrians in")
    waypoints = np.vstack(wps) if wps else np.zeros((0, 2))
    counts = split_counts(n_peds, [g.weight for g in config.groups])
    pos = np.zeros((n_peds, 2))
    speed = np.zeros(n_peds)
    route = np.zeros(n_peds, dtype=np.int64)
    nxt = np.zeros(n_peds, dtype=np.int64)
    group = np.full(n_peds, -1, dtype=np.int64)
    behaviour = np.zeros(n_peds, dtype=np.int64)
    placed_mask = np.zeros(n_peds, dtype=bool)
    starts = np.asarray(route_start, dtype=np.int64)
    lens = np.asarray(route_len, dtype=np.int64)
    placed = 0
    social_id = 0
    flows: list[FlowPlan] = []

    def place(g: PedestrianGroup, slots: list[int], rid: int, v0: float, anchor: np.ndarray,
              wp: int) -> None:
        nonlocal social_id
        for m, i in enumerate(slots):
            pos[i] = _free_point(anchor, r, 0.6 * m, static_map, pos[placed_mask], keep_clear,
                                 rng)
            placed_mask[i] = True
            speed[i] = v0
            route[i] = rid
            nxt[i] = wp
            group[i] = social_id if len(slots) > 1 else -1
            behaviour[i] = int(rng.choice(4, p=g.behaviours.weights()))
        social_id += 1

    for g, count, rids in zip(config.groups, counts, group_routes, strict=True):
        if g.flow is not None:
            flows.append(FlowPlan(g, np.arange(placed, placed + count), np.asarray(rids),
                                  static_map))
            placed += count
            continue
        left = count
        while left > 0:
            size = int(rng.integers(g.group_size[0], g.group_size[1] + 1))
            size = min(size, left)
            rid = int(rng.choice(rids))
            s = g.speed
            v0 = float(np.clip(rng.normal(s.mean, s.std), s.min, s.max))
            anchor, wp = _anchor(g.spawn, waypoints, route_start[rid], route_len[rid], rng)
            place(g, list(range(placed, placed + size)), rid, v0, anchor, wp)
            placed += size
            left -= size
    for plan in flows:
        g = plan.group
        arrivals = prefill_count(g, rng)
        free = plan.slots.tolist()
        while arrivals > 0 and free:
            size = min(int(rng.integers(g.group_size[0], g.group_size[1] + 1)), len(free))
            rid = int(rng.choice(plan.routes))
            s = g.speed
            v0 = float(np.clip(rng.normal(s.mean, s.std), s.min, s.max))
            anchor, wp = along_route(waypoints[starts[rid]:starts[rid] + lens[rid]], False,
                                     rng)
            place(g, free[:size], rid, v0, anchor, wp)
            free = free[size:]
            arrivals -= 1
    active = None
    if flows:
        active = placed_mask
        pos[~active] = np.nan
    return CrowdLayout(pos, speed, route, nxt, group, behaviour, waypoints, starts, lens,
                       active, tuple(flows))


def prefill_count(g: PedestrianGroup, rng: np.random.Generator) -> int:
    """How many arrivals (social groups) of one-way group ``g`` are on its routes at the
    start: none without ``prefill``, its whole pool for ``keep`` (a large number, cut by the
    pool), and for ``poisson`` / ``regular`` arrivals the steady state
    (:meth:`~navkit.scenario.PedestrianGroup.steady_arrivals`): Poisson distributed for
    ``poisson``, rounded for ``regular``."""
    flow = g.flow
    assert flow is not None
    if not flow.prefill:
        return 0
    if flow.arrivals == "keep":
        return int(np.iinfo(np.int64).max)
    mean = g.steady_arrivals()
    return int(rng.poisson(mean)) if flow.arrivals == "poisson" else round(mean)


def along_route(points: np.ndarray, closed: bool, rng: np.random.Generator
                ) -> tuple[np.ndarray, int]:
    """A point uniformly distributed along the length of a route's waypoints (K, 2) (closing
    the loop if ``closed``) and the index of the waypoint it walks to next."""
    k = len(points)
    ends = np.vstack([points, points[:1]]) if closed else points
    lengths = np.hypot(*np.diff(ends, axis=0).T)
    total = lengths.sum()
    p = lengths / total if total > 0 else None
    leg = int(rng.choice(len(lengths), p=p))
    t = rng.uniform()
    a, b = ends[leg], ends[leg + 1]
    return a + t * (b - a), (leg + 1) % k


def _anchor(spawn, waypoints, start, length, rng) -> tuple[np.ndarray, int]:
    """A start point for a new group and the index of its next waypoint in the route: in
    ``spawn``, else uniformly distributed along the route's length (a leg chosen with
    probability proportional to its length, so that long legs are as densely walked as short
    ones; navkit 0.1 chose loop legs uniformly)."""
    if spawn is not None:
        x0, y0, x1, y1 = spawn.rect
        return np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)]), int(rng.integers(length))
    return along_route(waypoints[start:start + length], True, rng)


def _free_point(anchor, radius, spread, static_map, others, keep_clear, rng) -> np.ndarray:
    for attempt in range(200):
        jitter = 0.5 + spread + 0.02 * attempt
        p = anchor + rng.uniform(-jitter, jitter, size=2)
        if static_map.clearance(p[None])[0] <= radius + 0.05:
            continue
        if segment_blocked(anchor[0], anchor[1], p[0], p[1], static_map.segments,
                           static_map.circles):
            continue  # never start on the far side of a wall from the route
        if np.hypot(*(p - keep_clear)) < 1.5:
            continue
        if len(others) and np.min(np.hypot(*(others - p).T)) < 2.0 * radius + 0.05:
            continue
        return p
    raise ValueError(f"crowd: no free place to start a pedestrian near {anchor.round(2).tolist()}"
                     " (too many pedestrians for the routes?)")
