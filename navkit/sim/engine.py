"""The stepping engine: crowd, robot, contacts and sensors advanced in fixed steps.

One step of ``dt`` seconds (default 0.05 s, the lidar's 20 Hz): the crowd reacts to the robot
and moves (social force, walls enforced), the robot's command is clipped and integrated and its
contacts resolved by pymunk, then the lidar scans and odometry is read. Each step returns an
immutable :class:`Snapshot` that rendering, perception and metrics read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navkit.contract import RobotSpec, Unicycle, robot_spec
from navkit.crowd.crowd import Crowd
from navkit.crowd.social_force import SocialForceParams
from navkit.crowd.spawning import spawn_crowd
from navkit.scenario import LidarConfig, Scenario
from navkit.sensors.lidar import Lidar
from navkit.sensors.odometry import Odometry
from navkit.sim.physics import CollisionEvent, RobotContacts
from navkit.sim.seeding import SeedLike, as_seed_sequence, named_stream
from navkit.world.static_world import static_world


@dataclass(frozen=True)
class Snapshot:
    """The world after one step. Poses are (x, y, theta) in the world frame [m, rad].

    ``scan`` (beams,) [m] is in the robot frame, beam k at
    ``scan_angle_min + k * scan_angle_increment``; ``collisions`` lists the contacts that began
    during this step; ``in_contact`` is True while the robot touches anything.
    """

    time: float
    step: int
    robot_pose: np.ndarray
    robot_twist: np.ndarray
    odom_pose: np.ndarray
    ped_positions: np.ndarray
    ped_velocities: np.ndarray
    ped_ids: np.ndarray
    ped_radius: float
    scan: np.ndarray
    scan_angle_min: float
    scan_angle_increment: float
    collisions: tuple[CollisionEvent, ...]
    in_contact: bool


class Simulation:
    """A scenario brought to life. ``peds`` overrides the scenario's crowd size."""

    def __init__(self, scenario: Scenario, peds: int | None = None, seed: SeedLike = 0,
                 lidar: LidarConfig | None = None, robot: RobotSpec | None = None):
        self.scenario = scenario
        self.n_peds = scenario.crowd.size if peds is None else int(peds)
        if self.n_peds < 0:
            raise ValueError("peds must be >= 0")
        self.seed = as_seed_sequence(seed)
        self.static_map, self.grid, self.static_index = static_world(scenario)
        self.robot_spec = robot or robot_spec(scenario.robot.profile, scenario.robot.radius)
        self.dt = scenario.sim.dt
        self.lidar = Lidar(lidar or scenario.sensors.lidar)
        self.robot_visible = scenario.robot.visible_to_crowd
        self._rngs: dict[str, np.random.Generator] = {}
        self.crowd: Crowd | None = None
        self.robot: Unicycle | None = None

    def rng(self, name: str) -> np.random.Generator:
        """The random stream of consumer ``name`` (created on first use, then reused)."""
        if name not in self._rngs:
            self._rngs[name] = named_stream(self.seed, name)
        return self._rngs[name]

    def reset(self, robot_pose: tuple[float, float, float] | None = None) -> Snapshot:
        """Start over: every random stream back at its start, a new crowd, the robot at its
        start pose."""
        for name, gen in self._rngs.items():  # re-seed in place: held references stay valid
            gen.bit_generator.state = named_stream(self.seed, name).bit_generator.state
        sc = self.scenario
        pose = np.array(robot_pose if robot_pose is not None else sc.robot.start, dtype=float)
        layout = spawn_crowd(sc.crowd, self.n_peds, self.static_map, pose[:2],
                             self.rng("crowd-spawn"))
        self.crowd = Crowd(layout, self.static_index, sc.crowd.radius, sc.crowd.robot_force,
                           self.robot_spec.radius, sc.crowd.model,
                           params=SocialForceParams(group_model=sc.crowd.group_model),
                           flow_rng=self.rng("crowd-flow") if layout.flows else None)
        self.robot = Unicycle(self.robot_spec, tuple(pose))
        self.contacts = RobotContacts(self.static_map.segments, self.static_map.circles,
                                      self.robot_spec.radius, sc.crowd.radius)
        self.contacts.place_robot(pose[0], pose[1])
        self.odometry = Odometry(sc.sensors.odometry)
        self.time = 0.0
        self.step_count = 0
        return self._snapshot(())

    def place_robot(self, pose: tuple[float, float, float]) -> None:
        """Move the robot to ``pose`` at rest (used to restart after a failed leg)."""
        assert self.robot is not None, "call reset() first"
        self.robot.pose[:] = pose
        self.robot.twist[:] = 0.0
        self.contacts.place_robot(pose[0], pose[1])

    def step(self, v: float, w: float) -> Snapshot:
        """Advance by one ``dt`` with the command (v [m/s], w [rad/s])."""
        assert self.robot is not None and self.crowd is not None, "call reset() first"
        dt = self.dt
        robot = self.robot
        th = robot.pose[2]
        robot_vel = robot.twist[0] * np.array([np.cos(th), np.sin(th)])
        self.crowd.step(robot.pose[:2], robot_vel, self.robot_visible, self.rng("crowd"), dt)
        robot.apply(v, w, dt)
        # the unicycle integrated freely; contacts decide where the body really ends up
        prev = self.contacts.robot.position
        target = robot.pose[:2].copy()
        self.contacts.events.clear()
        x, y = self.contacts.step(target, *self.crowd.present(), self.time + dt, dt)
        robot.pose[0] = x
        robot.pose[1] = y
        if self.contacts.touching:
            moved = np.hypot(x - prev.x, y - prev.y)
            robot.twist[0] = min(robot.twist[0], moved / dt)
        self.time += dt
        self.step_count += 1
        return self._snapshot(tuple(self.contacts.events))

    def _snapshot(self, events: tuple[CollisionEvent, ...]) -> Snapshot:
        assert self.robot is not None and self.crowd is not None
        crowd = self.crowd
        ped_pos, ped_vel, ped_ids = crowd.present()  # those a flow holds back are not there
        ped_circles = np.empty((len(ped_pos), 3))
        ped_circles[:, :2] = ped_pos
        ped_circles[:, 2] = crowd.radius
        circles = np.concatenate([self.static_map.circles, ped_circles])
        pose = self.robot.pose.copy()
        scan = self.lidar.scan(pose, self.static_map.segments, circles, self.rng("lidar"))
        odom = self.odometry.read(pose, self.dt if self.step_count else 0.0,
                                  self.rng("odometry"))
        return Snapshot(
            time=self.time, step=self.step_count, robot_pose=pose,
            robot_twist=self.robot.twist.copy(), odom_pose=odom,
            ped_positions=ped_pos.copy(), ped_velocities=ped_vel.copy(),
            ped_ids=ped_ids, ped_radius=crowd.radius, scan=scan,
            scan_angle_min=self.lidar.angle_min, scan_angle_increment=self.lidar.angle_increment,
            collisions=events, in_contact=bool(self.contacts.touching))


__all__ = ["Simulation", "Snapshot"]
