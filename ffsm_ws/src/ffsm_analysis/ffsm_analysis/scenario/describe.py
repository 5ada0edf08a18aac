"""What the analysis sees of a robot, and where the end effector of a configuration is.

Joints, limits and their sources, frames, masses, and the end-effector pose of a configuration
(forward kinematics of Section 2).  ROS-free: ``/ffsm/describe_robot`` converts
:class:`RobotSummary` into a response, a notebook calls :func:`describe_robot` directly.
Limits are those in force for a request without ``ConstraintLimits``: the model's (URDF / DH
YAML ``<limit>``) overridden field by field by the scenario (``Scenario.limit_sources`` says
which).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.poses import EULER_CONVENTION, vector_from_pose
from ffsm_analysis.scenario.config import Scenario

LIMIT_FIELDS = ('q_min', 'q_max', 'qdot_max', 'tau_min', 'tau_max')


@dataclass
class JointInfo:
    """One arm joint: type, the limits in force (+-inf: unbounded) and their sources."""

    name: str
    type: str                       # 'revolute', 'continuous' or 'prismatic'
    child_link: str
    limits: dict[str, float]        # LIMIT_FIELDS -> value (SI)
    sources: dict[str, str]         # LIMIT_FIELDS -> 'urdf', 'dh_yaml', 'scenario', ...
    unbounded: bool                 # no joint-angle constraint


@dataclass
class RobotSummary:
    """The robot of a scenario as the analysis uses it, and the EE pose of one configuration."""

    scenario: str
    model_source: str
    joints: list[JointInfo]
    frame_names: list[str]
    link_names: list[str]           # bodies of the dynamics: base, then one per joint
    link_masses: list[float]        # kg (the last link without payload)
    base_mass: float
    arm_mass: float
    payload_mass: float             # the scenario's nominal payload (lambda = 1)
    payload_frame: str
    last_link_frame: str
    end_effector_frame: str
    q: np.ndarray
    configuration: str              # name of q ('' for an explicit q)
    base_pose: pin.SE3
    ee_pose: pin.SE3                # inertial frame
    ee_pose_vector: np.ndarray      # [x, y, z, phi_1, phi_2, phi_3] (m, rad), EULER_CONVENTION
    euler_convention: str = EULER_CONVENTION
    warnings: list[str] = field(default_factory=list)
    geometry: GeometrySummary | None = None
    # The nominal payload (lambda = 1, issue #35 F16): CoM (m) and inertia about the CoM
    # (kg m^2, 3x3) in the last link's frame Sigma_n, and in the inertial frame at ``q``.
    payload_com_last_link: np.ndarray = field(default_factory=lambda: np.zeros(3))
    payload_inertia_last_link: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    payload_com_inertial: np.ndarray = field(default_factory=lambda: np.zeros(3))
    payload_inertia_inertial: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass
class GeometrySummary:
    """The collision scene (issue #30): objects, active pairs and the closest pairs.

    ``min_clearance``/``min_clearance_pair``: at the configuration described; ``named``: the
    closest pair at each named configuration (signed distance, m; < 0: overlap).
    """

    objects: list[str]
    pairs: list[str]                  # 'a | b (group)'
    min_clearance: float
    min_clearance_pair: str
    named: dict[str, tuple[float, str]] = field(default_factory=dict)


def geometry_summary(scenario: Scenario, q_full: np.ndarray) -> GeometrySummary:
    """The scene's objects and pairs, the closest pair at ``q_full`` and at each named one."""
    sysm = scenario.system
    scene = sysm.collision_scene(scenario.payload)
    data, sd = sysm.model.createData(), scene.create_data()
    d, pair = scene.closest(sysm.model, data, sd, q_full)
    named = {}
    for name in sorted(scenario.named_configurations):
        qn = sysm.configuration(scenario.configuration(name), scenario.base_pose_ini)
        named[name] = scene.closest(sysm.model, data, sd, qn)
    return GeometrySummary(scene.describe(),
                           [f'{n} ({g})' for n, g in zip(scene.pair_names, scene.pair_groups,
                                                         strict=True)], d, pair, named)


def model_kind(scenario: Scenario) -> str:
    """Source name of the model's own limits: 'urdf' or 'dh_yaml'."""
    src = scenario.model_file
    return 'urdf' if src == 'robot_description' or Path(src).suffix == '.urdf' else 'dh_yaml'


def joint_types(scenario: Scenario) -> list[str]:
    """'revolute', 'continuous' or 'prismatic' per arm joint (the model's own joint types)."""
    return list(scenario.system.joint_types)


def _source(scenario: Scenario, name: str) -> str:
    raw = scenario.limit_sources.get(name, 'model').split(' (')[0]
    return model_kind(scenario) if raw == 'model' else raw


def _check_q(q: np.ndarray, scenario: Scenario, field_name: str) -> np.ndarray:
    sysm, lim = scenario.system, scenario.limits
    q = np.asarray(q, dtype=float).ravel()
    if q.size != sysm.n:
        raise ValueError(f'{field_name}: expected {sysm.n} values (joints {sysm.joint_names}), '
                         f'got {q.size}')
    for i, v in enumerate(q):
        if not math.isfinite(v):
            raise ValueError(f'{field_name}: joint {sysm.joint_names[i]!r} must be finite, got '
                             f'{v}')
        if not lim.q_min[i] <= v <= lim.q_max[i]:
            raise ValueError(f'{field_name}: joint {sysm.joint_names[i]!r} = {v:.6g} rad is '
                             f'outside its limits [{lim.q_min[i]:.6g}, {lim.q_max[i]:.6g}] rad')
    return q


def _payload_at_one(summary: RobotSummary, scenario: Scenario, last_link: pin.SE3) -> None:
    """The payload's CoM and inertia at lambda = 1 in Sigma_n and, by ``last_link``, inertial."""
    p = scenario.payload
    com, inertia = np.asarray(p.com, dtype=float), p.inertia_matrix_of(1.0)
    summary.payload_com_last_link, summary.payload_inertia_last_link = com.copy(), inertia
    summary.payload_com_inertial = last_link.act(com)
    rot = last_link.rotation
    summary.payload_inertia_inertial = rot @ inertia @ rot.T


def describe_robot(scenario: Scenario, q: np.ndarray | None = None,
                   base_pose: pin.SE3 | None = None, configuration: str = '') -> RobotSummary:
    """Summary of ``scenario``'s robot and the end-effector pose of a configuration.

    ``q`` (rad, model joint order), else the named ``configuration``, else the scenario's
    default configuration; ``base_pose`` (inertial) defaults to the scenario's x_b_ini.  An
    explicit ``q`` must be finite and inside the joint-angle limits in force (``ValueError``
    naming the joint).
    """
    sysm = scenario.system
    model = sysm.model
    if q is not None and len(q):
        q_used, name = _check_q(q, scenario, 'q'), ''
    else:
        name = configuration or scenario.default_configuration
        try:
            q_used = scenario.configuration(name)
        except KeyError as exc:
            raise ValueError(str(exc.args[0]).replace('task.named_configuration',
                                                      'named_configuration')) from exc
    base = scenario.base_pose_ini if base_pose is None else base_pose
    data = model.createData()
    pin.framesForwardKinematics(model, data, sysm.configuration(q_used, base))
    ee = data.oMf[sysm.ee_id].copy()

    lim = scenario.limits
    types = joint_types(scenario)
    joints = []
    for i, jname in enumerate(sysm.joint_names):
        joints.append(JointInfo(
            name=jname, type=types[i], child_link=sysm.body_name(i + 2),
            limits={f: float(getattr(lim, f)[i]) for f in LIMIT_FIELDS},
            sources={f: _source(scenario, f) for f in LIMIT_FIELDS},
            unbounded=bool(sysm.unbounded[i] or not np.isfinite(lim.q_min[i])
                           or not np.isfinite(lim.q_max[i]))))
    bodies = list(range(1, model.njoints))
    masses = [float(sysm.link_inertia.mass if j == sysm.last_joint else model.inertias[j].mass)
              for j in bodies]
    frames = []
    for f in model.frames:
        if f.name != 'universe' and f.name not in frames:
            frames.append(f.name)
    summary = RobotSummary(
        scenario=scenario.name, model_source=scenario.model_file, joints=joints,
        frame_names=frames, link_names=[sysm.body_name(j) for j in bodies], link_masses=masses,
        base_mass=masses[0], arm_mass=float(sum(masses[1:])),
        payload_mass=float(scenario.payload.mass),
        payload_frame=scenario.payload.frame or sysm.last_link_frame,
        last_link_frame=sysm.last_link_frame, end_effector_frame=sysm.ee_frame_name,
        q=q_used, configuration=name, base_pose=base, ee_pose=ee,
        ee_pose_vector=vector_from_pose(ee))
    _payload_at_one(summary, scenario, data.oMi[sysm.last_joint])
    if not sysm.geometry_error:
        summary.geometry = geometry_summary(scenario, sysm.configuration(q_used, base))
    summary.warnings = warnings(scenario, summary)
    return summary


def warnings(scenario: Scenario, summary: RobotSummary) -> list[str]:
    """What may make an analysis of this robot mislead, for a user to check first."""
    out = list(scenario.notes)
    if summary.base_mass < summary.arm_mass:
        out.append(f'the free-floating base ({summary.base_mass:.6g} kg, link '
                   f'{summary.link_names[0]!r}) is lighter than the arm ({summary.arm_mass:.6g} '
                   'kg): is the root link really the spacecraft?')
    lim = scenario.limits
    for name in ('qdot_max', 'tau_min', 'tau_max'):
        bad = [j for j, v in zip(scenario.system.joint_names, getattr(lim, name), strict=True)
               if not math.isfinite(v)]
        if bad:
            out.append(f'limits.{name}: joints {bad} have no limit in the model or the '
                       'scenario: an analysis needs them in the request (ConstraintLimits)')
    geo = summary.geometry
    if geo is not None and geo.min_clearance < 0.0:
        out.append(f'collision geometry: the configuration described is in collision '
                   f'({geo.min_clearance_pair} overlap by {-geo.min_clearance:.3g} m)')
    return out
