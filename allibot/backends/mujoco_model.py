"""Build the MuJoCo model of the Alli-bot and its terrain from the shared geometry (MjSpec)."""

from __future__ import annotations

import math

import mujoco

from allibot.backends.base import gravity_vector
from allibot.robot.geometry import JOINT_NAMES, RobotGeometry

ROBOT_CONTYPE, GROUND_CONTYPE = 2, 1  # robot parts touch the ground, never each other
ARMATURE = 0.002  # kg·m², reflected rotor inertia of a hobby servo's gear train


def build_spec(
    geometry: RobotGeometry,
    friction: float,
    slope_deg: float,
    timestep: float,
    solver_iterations: int,
    ground: bool = True,
) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = "allibot"
    spec.compiler.degree = False
    spec.option.timestep = timestep
    spec.option.gravity = gravity_vector(slope_deg)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.iterations = solver_iterations
    # Pyramidal cones: the gait speeds of elliptic ones, at less cost per step (docs/backends.md).
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL

    if ground:
        plane = spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
        plane.friction = [friction, 0.005, 0.0001]
        plane.priority = 1  # the terrain's friction governs every contact with it
        plane.contype, plane.conaffinity = GROUND_CONTYPE, ROBOT_CONTYPE
        plane.rgba = [0.55, 0.5, 0.45, 1]

    bodies = {}
    for link in geometry.links:
        parent = spec.worldbody if link.parent is None else bodies[link.parent]
        pos = [0, 0, geometry.link_height] if link.parent is None else link.pos
        body = parent.add_body(name=link.name, pos=pos)
        if link.joint is None:
            body.add_freejoint(name="root")
        else:
            _servo_joint(spec, body, link.joint, link.joint_axis, geometry)
        _robot_geom(
            body,
            mujoco.mjtGeom.mjGEOM_BOX,
            size=link.half_size,
            pos=link.center,
            mass=link.mass,
            rgba=[0.35, 0.4, 0.3, 1],
        )
        for k, wheel_pos in enumerate(link.wheels):
            wheel = body.add_body(name=f"{link.name}_wheel{k}", pos=wheel_pos)
            wheel.add_joint(
                name=f"{link.name}_wheel{k}_axle",
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[0, 1, 0],
                damping=geometry.wheel_damping,
            )
            # A thin wheel touches the floor at one point: a sphere on the axle has the same contact
            # (rolls along the body, slides across it) at one contact instead of a cylinder's four.
            _robot_geom(
                wheel,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[geometry.wheel_radius, 0, 0],
                mass=geometry.wheel_mass,
                rgba=[0.1, 0.1, 0.1, 1],
            )
        bodies[link.name] = body

    for leg in geometry.legs:
        hip = bodies[leg.parent].add_body(name=f"{leg.name}_thigh", pos=leg.hip_pos)
        _servo_joint(spec, hip, leg.hip_joint, (0, 0, 1), geometry)
        _robot_geom(
            hip,
            mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, *leg.knee_pos],
            size=[geometry.thigh_radius, 0, 0],
            mass=geometry.thigh_mass,
            rgba=[0.8, 0.6, 0.2, 1],
        )
        knee = hip.add_body(name=f"{leg.name}_shank", pos=leg.knee_pos)
        _servo_joint(spec, knee, leg.knee_joint, (1, 0, 0), geometry)
        _robot_geom(
            knee,
            mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, *leg.foot_pos],
            size=[geometry.thigh_radius * 0.8, 0, 0],
            mass=geometry.shank_mass,
            rgba=[0.8, 0.6, 0.2, 1],
        )
        foot = _robot_geom(
            knee,
            mujoco.mjtGeom.mjGEOM_SPHERE,
            name=f"{leg.name}_foot",
            pos=leg.foot_pos,
            size=[geometry.foot_radius, 0, 0],
            mass=geometry.foot_mass,
            rgba=[0.1, 0.1, 0.1, 1],
        )
        # Above the ground's priority: a foot's contact takes the floor's friction times its grip.
        foot.priority = 2
        foot.friction = [friction * geometry.foot_grip, 0.005, 0.0001]

    for name, marker in (("red_marker", geometry.red_marker), ("green_marker", geometry.green_marker)):
        bodies[marker.link].add_site(name=name, pos=marker.pos, size=[0.015, 0, 0], rgba=marker.rgba)
    return spec


def _robot_geom(body, geom_type, mass: float, rgba, name: str = "", **placement) -> mujoco.MjsGeom:
    geom = body.add_geom(name=name, type=geom_type, mass=mass, rgba=rgba, **placement)
    geom.contype, geom.conaffinity = ROBOT_CONTYPE, GROUND_CONTYPE
    geom.condim = 3
    return geom


def _servo_joint(spec, body, name: str, axis, geometry: RobotGeometry) -> None:
    """A hinge driven by a position servo: stiffness, stall torque and joint limit from the config."""
    limit = math.radians(geometry.joint_limits_deg[JOINT_NAMES.index(name)])
    body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=axis,
        range=[-limit, limit],
        armature=ARMATURE,
        damping=0.01,
    )
    servo = geometry.servo
    actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    actuator.set_to_position(kp=servo.kp_nm_per_rad, dampratio=servo.damping_ratio)
    actuator.ctrlrange = [-limit, limit]
    actuator.forcelimited = True
    actuator.forcerange = [-servo.stall_torque_nm, servo.stall_torque_nm]
