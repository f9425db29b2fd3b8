"""The robot's contacts through pymunk (pedestrians are kept out of the static geometry by the
crowd itself, :mod:`navkit.crowd.walls`).

The robot is a dynamic pymunk (Chipmunk2D) body. Walls and obstacles are static shapes and the
pedestrians near the robot are kinematic shapes, so the physics engine resolves the robot's
contacts (it stops at a wall and is shoved by a pedestrian) and reports each contact as a
:class:`CollisionEvent` with the other body's identity and the time. Only pedestrians within
reach of the robot are synchronised into pymunk each step, which keeps the cost independent
of the crowd size; pooled bodies wait far away, each at its own spot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

_ROBOT, _STATIC, _PED = 1, 2, 3
_PARK = (-1.0e4, -1.0e4)  # where pooled pedestrian bodies wait when far from the robot


@dataclass(frozen=True)
class CollisionEvent:
    """The robot started touching something. ``kind`` is 'pedestrian' or 'static';
    ``other`` the pedestrian id or the static shape's index; ``time`` [s]; ``position`` the
    robot's position (x, y) [m] at contact."""

    time: float
    kind: str
    other: int
    position: tuple[float, float]


class RobotContacts:
    """The pymunk space holding the robot, the static map and nearby pedestrians."""

    def __init__(self, segments: np.ndarray, circles: np.ndarray, robot_radius: float,
                 ped_radius: float):
        self.space = pymunk.Space()
        self.space.collision_slop = 0.001
        for k, (x1, y1, x2, y2) in enumerate(segments.tolist()):
            shape = pymunk.Segment(self.space.static_body, (x1, y1), (x2, y2), 0.0)
            self._static(shape, k)
        for k, (cx, cy, r) in enumerate(circles.tolist()):
            shape = pymunk.Circle(self.space.static_body, r, (cx, cy))
            self._static(shape, len(segments) + k)
        self.robot = pymunk.Body(80.0, math.inf)
        self.robot_shape = pymunk.Circle(self.robot, robot_radius)
        self.robot_shape.collision_type = _ROBOT
        self.robot_shape.elasticity = 0.0
        self.robot_shape.friction = 0.0
        self.space.add(self.robot, self.robot_shape)
        self.reach = robot_radius + ped_radius + 0.5
        self.ped_radius = ped_radius
        self._ped_bodies: list[pymunk.Body] = []
        self._ped_shapes: list[pymunk.Circle] = []
        self._active = 0
        self.events: list[CollisionEvent] = []
        self.touching: set[tuple[str, int]] = set()
        self.time = 0.0
        self.space.on_collision(_ROBOT, _STATIC, begin=self._begin, separate=self._separate)
        self.space.on_collision(_ROBOT, _PED, begin=self._begin, separate=self._separate)

    def _park(self, slot: int) -> tuple[float, float]:
        return (_PARK[0] - 10.0 * slot, _PARK[1])

    def _grow_pool(self, size: int) -> None:
        while len(self._ped_bodies) < size:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.position = self._park(len(self._ped_bodies))
            shape = pymunk.Circle(body, self.ped_radius)
            shape.collision_type = _PED
            shape.elasticity = 0.0
            shape.friction = 0.0
            shape.ped_id = -1
            self.space.add(body, shape)
            self._ped_bodies.append(body)
            self._ped_shapes.append(shape)

    def _static(self, shape: pymunk.Shape, index: int) -> None:
        shape.collision_type = _STATIC
        shape.elasticity = 0.0
        shape.friction = 0.0
        shape.static_index = index
        self.space.add(shape)

    def _other(self, arbiter: pymunk.Arbiter) -> tuple[str, int]:
        a, b = arbiter.shapes
        other = b if a is self.robot_shape else a
        if other.collision_type == _PED:
            return "pedestrian", int(other.ped_id)
        return "static", int(other.static_index)

    def _begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        key = self._other(arbiter)
        self.touching.add(key)
        p = self.robot.position
        self.events.append(CollisionEvent(self.time, key[0], key[1], (p.x, p.y)))

    def _separate(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.touching.discard(self._other(arbiter))

    def place_robot(self, x: float, y: float) -> None:
        self.robot.position = (x, y)
        self.robot.velocity = (0.0, 0.0)
        self.space.reindex_shapes_for_body(self.robot)

    def step(self, target_xy: np.ndarray, ped_pos: np.ndarray, ped_vel: np.ndarray,
             ped_ids: np.ndarray, time: float, dt: float) -> tuple[float, float]:
        """Drive the robot towards ``target_xy`` over ``dt`` [s]; return where it ended up.

        Contacts that begin during the step are appended to ``events``.
        """
        self.time = time
        rp = self.robot.position
        near = np.nonzero(np.hypot(ped_pos[:, 0] - rp.x, ped_pos[:, 1] - rp.y) < self.reach)[0]
        self._grow_pool(len(near))
        for slot, i in enumerate(near.tolist()):
            body = self._ped_bodies[slot]
            body.position = (float(ped_pos[i, 0]), float(ped_pos[i, 1]))
            body.velocity = (float(ped_vel[i, 0]), float(ped_vel[i, 1]))
            self._ped_shapes[slot].ped_id = int(ped_ids[i])
        for slot in range(len(near), self._active):
            self._ped_bodies[slot].position = self._park(slot)
            self._ped_bodies[slot].velocity = (0.0, 0.0)
        self._active = len(near)
        self.robot.velocity = ((target_xy[0] - rp.x) / dt, (target_xy[1] - rp.y) / dt)
        self.space.step(dt)
        p = self.robot.position
        self.robot.velocity = (0.0, 0.0)
        return p.x, p.y
