"""Kinematic tree of the Alli-bot computed once from the robot config.

Frames: x forward, y left, z up. The front torso is the root (it carries the red marker);
the head hangs in front of it, the rear torso and the two tail links behind. Every body
joint is a yaw hinge whose positive sense bends the body the same way: the part in front
of the joint turns left (counter-clockwise) relative to the part behind it. Every hip is a
yaw hinge about +z (a positive angle swings a left foot backwards and a right foot
forwards); every knee a hinge about the thigh-normal horizontal axis +x of the hip frame
(a positive angle lifts a left foot outwards, a negative one a right foot).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from allibot.core.errors import ConfigError
from allibot.robot.servo import ServoConfig

BODY_JOINTS = ("head_joint", "torso_joint", "tail_joint_2", "tail_joint_1")
LEG_NAMES = ("front_left", "front_right", "rear_left", "rear_right")  # legs 1..4
HIP_JOINTS = tuple(f"{leg}_hip" for leg in LEG_NAMES)
KNEE_JOINTS = tuple(f"{leg}_knee" for leg in LEG_NAMES)
JOINT_NAMES = BODY_JOINTS + HIP_JOINTS + KNEE_JOINTS  # the order of θ = [θ_B, θ_H, θ_K]


@dataclass(frozen=True)
class Link:
    """A spine link: body frame at its joint to the parent (root: at its centre)."""

    name: str
    parent: str | None
    joint: str | None
    joint_axis: tuple[float, float, float]
    pos: np.ndarray  # body frame origin in the parent's body frame
    center: np.ndarray  # box centre in the body frame
    half_size: np.ndarray
    mass: float
    wheels: tuple[np.ndarray, ...]  # wheel centres in the body frame


@dataclass(frozen=True)
class Leg:
    name: str
    parent: str  # the torso link it hangs from
    hip_joint: str
    knee_joint: str
    hip_pos: np.ndarray  # in the parent's body frame
    knee_pos: np.ndarray  # in the hip frame
    foot_pos: np.ndarray  # in the knee frame
    side: float  # +1 left, -1 right


@dataclass(frozen=True)
class Marker:
    link: str
    pos: np.ndarray  # in the link's body frame
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class RobotGeometry:
    links: tuple[Link, ...]
    legs: tuple[Leg, ...]
    red_marker: Marker
    green_marker: Marker
    link_height: float  # height of the spine's centre line above the ground when standing
    joint_limits_deg: np.ndarray  # |θ| limit per joint in JOINT_NAMES order
    thigh_mass: float
    shank_mass: float
    thigh_radius: float
    foot_radius: float
    foot_mass: float
    wheel_radius: float
    wheel_mass: float
    wheel_damping: float
    servo: ServoConfig
    foot_grip: float = 1.0  # the feet's friction: the floor's times this

    def in_root_frame(self, link_name: str, pos: np.ndarray) -> np.ndarray:
        """A point of a spine link (its body frame) in the root's frame at the zero pose."""
        frames = {link.name: link for link in self.links}
        p, link = np.array(pos, float), frames[link_name]
        while link.parent is not None:
            p, link = p + link.pos, frames[link.parent]
        return p

    @property
    def marker_centroid_in_root(self) -> np.ndarray:
        return 0.5 * (
            self.in_root_frame(self.red_marker.link, self.red_marker.pos)
            + self.in_root_frame(self.green_marker.link, self.green_marker.pos)
        )

    @property
    def total_mass(self) -> float:
        wheels = sum(len(link.wheels) for link in self.links)
        return (
            sum(link.mass for link in self.links)
            + len(self.legs) * (self.thigh_mass + self.shank_mass + self.foot_mass)
            + wheels * self.wheel_mass
        )


COLORS = {"red": (0.9, 0.1, 0.1, 1.0), "green": (0.1, 0.8, 0.1, 1.0)}


def build_geometry(robot) -> RobotGeometry:
    """From a ``RobotConfig`` to frames, sizes and limits."""
    links_cfg = list(robot.links)
    names = [link.name for link in links_cfg]
    if len(names) != 5 or names[1] != "front_torso":
        raise ConfigError(
            "robot.links: expected 5 links head, front_torso, rear_torso, tail_1, tail_2; "
            f"got [{', '.join(names)}]"
        )
    leg = robot.leg
    gap = robot.joint_gap
    z_link = leg.shank_length + leg.foot_radius - leg.foot_preload
    wheel_r = robot.wheel.radius
    mass = robot.mass_scale  # every mass below is scaled by it

    def wheels_of(cfg, center_x: float) -> tuple[np.ndarray, ...]:
        return tuple(np.array([center_x, y, wheel_r - z_link]) for y in cfg.wheels)

    def half(cfg) -> np.ndarray:
        return np.array([cfg.length / 2, cfg.width / 2, cfg.height / 2])

    head, front, rear, tail1, tail2 = links_cfg
    links = [
        Link(
            front.name,
            None,
            None,
            (0, 0, 1),
            np.zeros(3),
            np.zeros(3),
            half(front),
            front.mass * mass,
            wheels_of(front, 0.0),
        ),
        Link(
            head.name,
            front.name,
            BODY_JOINTS[0],
            (0, 0, 1),
            np.array([front.length / 2 + gap / 2, 0, 0]),
            np.array([gap / 2 + head.length / 2, 0, 0]),
            half(head),
            head.mass * mass,
            wheels_of(head, gap / 2 + head.length / 2),
        ),
    ]
    # Behind the root the child is the rear part: a positive bend turns the part in front left,
    # i.e. the child right, so those joints turn about -z.
    parent, parent_len_behind = front.name, front.length / 2
    for cfg, joint in ((rear, BODY_JOINTS[1]), (tail1, BODY_JOINTS[2]), (tail2, BODY_JOINTS[3])):
        center = np.array([-gap / 2 - cfg.length / 2, 0, 0])
        links.append(
            Link(
                cfg.name,
                parent,
                joint,
                (0, 0, -1),
                np.array([-parent_len_behind - gap / 2, 0, 0]),
                center,
                half(cfg),
                cfg.mass * mass,
                wheels_of(cfg, center[0]),
            )
        )
        parent, parent_len_behind = cfg.name, gap / 2 + cfg.length
    by_name = {link.name: link for link in links}

    legs = []
    for i, leg_name in enumerate(LEG_NAMES):
        torso = by_name[front.name if i < 2 else rear.name]
        side = 1.0 if i % 2 == 0 else -1.0
        offset = leg.front_hip_offset if i < 2 else leg.rear_hip_offset
        hip_pos = torso.center + np.array([offset, side * torso.half_size[1], 0.0])
        legs.append(
            Leg(
                leg_name,
                torso.name,
                HIP_JOINTS[i],
                KNEE_JOINTS[i],
                hip_pos,
                np.array([0.0, side * leg.thigh_length, 0.0]),
                np.array([0.0, 0.0, -leg.shank_length]),
                side,
            )
        )

    def marker(cfg, key: str) -> Marker:
        if cfg.link not in by_name:
            raise ConfigError(f"{key}.link: '{cfg.link}' is not one of {', '.join(by_name)}")
        link = by_name[cfg.link]
        pos = link.center + np.array([cfg.offset[0], cfg.offset[1], link.half_size[2]])
        return Marker(cfg.link, pos, COLORS.get(cfg.color, (1, 1, 0, 1)))

    limits = np.array([robot.body_joint_limit_deg] * 4 + [leg.hip_limit_deg] * 4 + [leg.knee_limit_deg] * 4)
    return RobotGeometry(
        links=tuple(links),
        legs=tuple(legs),
        red_marker=marker(robot.red_marker, "robot.red_marker"),
        green_marker=marker(robot.green_marker, "robot.green_marker"),
        link_height=z_link,
        joint_limits_deg=limits,
        thigh_mass=leg.thigh_mass * mass,
        shank_mass=leg.shank_mass * mass,
        thigh_radius=0.008,
        foot_radius=leg.foot_radius,
        foot_mass=leg.foot_mass * mass,
        wheel_radius=wheel_r,
        wheel_mass=robot.wheel.mass * mass,
        wheel_damping=robot.wheel.axle_damping,
        foot_grip=leg.foot_grip,
        servo=ServoConfig(**{f.name: getattr(robot.servo, f.name) for f in fields(ServoConfig)}),
    )
