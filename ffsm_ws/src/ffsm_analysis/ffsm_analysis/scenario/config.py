"""Scenario configuration: model, default task, payload, limits and search settings from YAML.

A scenario file (``config/paper.yaml``) may ``inherit`` another one and override its sections.
Keys ending in ``_deg`` / ``_deg_s`` are in degrees (human-facing); all others are SI/radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from ffsm_analysis.capacity.mlcc import SearchSettings
from ffsm_analysis.model.description import (
    PLACEHOLDER_RATE_EFFORT,
    ModelError,
    build_model,
    inertia_tensor,
    load_description,
    load_urdf,
)
from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.geometry import GeometryError, GeometrySpec, Shape, build_scene
from ffsm_analysis.model.mounting import (
    SpacecraftSpec,
    light_base_warning,
    mount_urdf,
    read_robot_file,
    root_link_name,
)
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.model.poses import displaced, pose_from_vector
from ffsm_analysis.motion.attitude_control import BaseControl
from ffsm_analysis.motion.constraints import ConstraintLimits, LimitsError, registered_families
from ffsm_analysis.motion.ik import IkSettings
from ffsm_analysis.motion.tracking import TrackingTask
from ffsm_analysis.motion.tracking_modes import as_mode
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError
from ffsm_analysis.scenario.schema import validate

PACKAGE_ROOT = Path(__file__).resolve().parents[2]


def share_dir() -> Path:
    """Folder holding ``config/`` and ``models/`` (installed share dir or the source tree)."""
    if (PACKAGE_ROOT / 'config').is_dir():
        return PACKAGE_ROOT
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory('ffsm_analysis'))
    except Exception:  # noqa: BLE001 - no ament index: fall back to the source layout
        return PACKAGE_ROOT


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_config_dict(path: str | Path) -> dict:
    """Read a scenario file, resolving ``inherit`` relative to it.

    ``_path`` is the file; ``_limit_origins`` maps each key of the ``limits`` section to the
    file that set it last (the shipped-scenario limit policy of :func:`load_scenario`).
    """
    p = Path(path)
    if not p.is_file():
        candidate = share_dir() / 'config' / (str(path) + ('' if p.suffix else '.yaml'))
        if not candidate.is_file():
            raise FileNotFoundError(f'config: no scenario file {str(path)!r}')
        p = candidate
    with open(p, encoding='utf-8') as f:
        cfg = yaml.safe_load(f) or {}
    if not isinstance(cfg, dict):
        raise ModelError(f'config: {str(p)!r} is not a mapping of scenario sections')
    validate(cfg, str(p))           # every key known (issue #33): a misspelling is an error
    limits = cfg.get('limits')
    own = {k: str(p) for k in limits} if isinstance(limits, dict) else {}
    origins: dict[str, str] = {}
    parent = cfg.pop('inherit', None)
    if parent:
        base = load_config_dict(p.parent / parent)
        origins = dict(base.pop('_limit_origins', {}))
        cfg = _merge(base, cfg)
    origins.update(own)
    cfg['_path'] = str(p)
    cfg['_limit_origins'] = origins
    return cfg


def shipped_config_dirs() -> list[Path]:
    """The package's own ``config/`` folders (source tree and installed share), resolved."""
    dirs = [PACKAGE_ROOT / 'config']
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory('ffsm_analysis')) / 'config')
    except Exception:  # noqa: BLE001 - no ament index: the source tree only
        pass
    return [d.resolve() for d in dirs if d.is_dir()]


def is_shipped_scenario(path: str | Path) -> bool:
    """True for a scenario file shipped with the package (not one the operator wrote)."""
    return Path(path).resolve().parent in shipped_config_dirs()


def model_limits(system: FreeFloatingManipulator) -> dict[str, np.ndarray]:
    """Joint limits the model itself gives (URDF ``<limit>``, DH YAML ``limits``).

    Unbounded joints (continuous, placeholder |q| >= 1e6) have no angle limit (+-inf);
    placeholder rates and efforts (>= 1e8) are unbounded (inf) as well.
    """
    big = PLACEHOLDER_RATE_EFFORT
    qdot = np.where(system.qdot_max >= big, np.inf, system.qdot_max)
    tau = np.where(system.tau_max >= big, np.inf, system.tau_max)
    return {'q_min': np.where(system.unbounded, -np.inf, system.q_min),
            'q_max': np.where(system.unbounded, np.inf, system.q_max),
            'qdot_max': qdot, 'tau_min': -tau, 'tau_max': tau}


def limit_sources(section: dict, system: FreeFloatingManipulator | None) -> dict[str, str]:
    """Where each constraint limit comes from: ``scenario``, ``model`` or ``unbounded``."""
    out = {}
    lim = model_limits(system) if system is not None else {}
    for name in ('q_min', 'q_max', 'qdot_max', 'tau_min', 'tau_max'):
        if any(k in section for k in (name, name + '_deg', name + '_deg_s')):
            out[name] = 'scenario'
        elif name in lim and np.all(np.isfinite(lim[name])):
            out[name] = 'model'
        elif name in lim:
            out[name] = 'model (unbounded: ' + ', '.join(
                n for n, v in zip(system.joint_names, lim[name], strict=True)
                if not np.isfinite(v)) + ')'
        else:
            out[name] = 'default'
    return out


def parse_limits(section: dict, n: int, system: FreeFloatingManipulator | None = None
                 ) -> ConstraintLimits:
    """Constraint limits: the scenario section (degree keys allowed) over the model's limits.

    Every registered family's fields (:class:`~ffsm_analysis.motion.constraints.LimitField`: SI key
    or
    ``_deg`` keys, its default).  Without ``system`` the paper's values are the defaults of the
    joint limits (+-180 deg, 1 deg/s, +-500 N m).
    """
    lim = model_limits(system) if system is not None else {
        'q_min': np.radians(np.full(n, -180.0)), 'q_max': np.radians(np.full(n, 180.0)),
        'qdot_max': np.radians(np.full(n, 1.0)), 'tau_min': np.full(n, -500.0),
        'tau_max': np.full(n, 500.0)}

    return ConstraintLimits.from_yaml(section, n, lim).validated(n)


PAPER_MODEL = 'paper_7dof.yaml'     # the paper's arm (Section 5): its limits are the defaults


def _given(section: dict, name: str) -> str:
    """The key of ``section`` that sets limit field ``name`` ('' if none)."""
    return next((k for k in (name, name + '_deg', name + '_deg_s') if k in section), '')


def limit_warnings(section: dict, paper_robot: bool, shipped: tuple[str, ...] = ()
                   ) -> list[str]:
    """What a ``limits`` section leaves to a default it should say (issue #35, F4, F17).

    Off the paper's robot, every field that falls back to the paper's value (base attitude
    5 deg, the Eq. 21 tolerances) is named, and so are the keys ``shipped`` (set by a shipped
    scenario for its own robot, kept for a ``robot_description``); so is a torque range set on
    one side only.
    """
    out = []
    if not paper_robot:
        paper = [f for c in registered_families() for f in c.fields
                 if f.default and f.shape in ('joints', 'xyz') and not _given(section, f.name)]
        if shipped:
            out.append(f'limits: {list(shipped)} come from a shipped scenario written for its '
                       'own robot, not this robot_description: set them in your scenario file')
        if paper:
            out.append('limits: the paper\'s defaults apply to ' + ', '.join(
                f'{f.name} ({f.default:g}{" deg" if f.angle else ""})' for f in paper)
                + ': set them for this robot in the scenario\'s limits (issue #35)')
    for lo, hi in (('tau_min', 'tau_max'), ('q_min', 'q_max')):
        one = [k for k in (lo, hi) if _given(section, k)]
        if len(one) == 1:
            other = hi if one[0] == lo else lo
            out.append(f'limits: {one[0]} is set without {other}, which stays at the '
                       f'model\'s value: the range may be asymmetric (set {other} too)')
    return out


def _shipped_keys(cfg: dict, section: dict, robot_description: str) -> tuple[str, ...]:
    """Limit keys a shipped scenario file sets, when a robot_description replaces its robot."""
    if not robot_description.strip():
        return ()
    origins = cfg.get('_limit_origins', {})
    return tuple(k for k in section if is_shipped_scenario(origins.get(k, cfg['_path'])))


def check_angle_units(section: dict, where: str = 'limits') -> None:
    """Refuse radian values that are surely degrees (issue #35, F6), naming the _deg key.

    Joint angles outside [-2 pi, 2 pi]; angle limits and tolerances (positive bounds such as
    ``base_attitude_max``) outside [0, pi].  Infinite values (unbounded) pass.
    """
    for c in registered_families():
        for f in c.fields:
            if not f.angle or f.check == 'rate' or f.name not in section:
                continue
            v = np.asarray(section[f.name] if section[f.name] is not None else [], dtype=float)
            bound = 2.0 * math.pi if f.check == 'bound' else math.pi
            bad = v[np.isfinite(v) & (np.abs(v) > bound)]
            if bad.size:
                raise LimitsError(
                    f'{where}.{f.name}: {bad[0]:g} rad is outside [{"-2 pi" if bound > 4 else "0"}'
                    f', {bound / math.pi:g} pi]; in degrees? use {f.name}_deg')


def base_control_of(task: dict) -> BaseControl:
    """``task.base_control`` and its controller keys (issue #22), validated."""
    return BaseControl(
        mode=str(task.get('base_control', 'free_floating') or 'free_floating'),
        kp=task.get('attitude_kp', 0.0), kd=task.get('attitude_kd', 0.0),
        torque_saturation=task.get('wheel_torque_saturation', ()) or (),
        momentum_saturation=task.get('wheel_momentum_saturation', ()) or ()).validated()


def parse_trajectory(points: Any, field_name: str = 'task.ee_trajectory') -> EeTrajectory | None:
    """Waypoints from YAML: a list of ``{time, pose: [x, y, z, phi_1, phi_2, phi_3], velocity}``.

    ``pose`` as the paper's pose vectors (m, rad, R = Rz Ry Rx); ``velocity`` (optional, all
    points or none) inertial ``[v; w]`` (m/s, rad/s).
    """
    if not points:
        return None
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        raise TaskError(f'{field_name}: expected a list of {{time, pose, velocity}} mappings')
    poses, times, vels = [], [], []
    for i, p in enumerate(points):
        if 'time' not in p or 'pose' not in p:
            raise TaskError(f'{field_name}: point {i}: needs time and pose')
        try:
            poses.append(pose_from_vector(np.asarray(p['pose'], dtype=float)))
            times.append(float(p['time']))
            if 'velocity' in p:
                vels.append(np.asarray(p['velocity'], dtype=float).reshape(6))
        except (TypeError, ValueError) as exc:
            raise TaskError(f'{field_name}: point {i}: {exc}') from exc
    if vels and len(vels) != len(points):
        raise TaskError(f'{field_name}: velocity: give it for all points or none')
    return EeTrajectory.from_poses(times, poses, np.array(vels) if vels else None)


def parse_payload(section: dict) -> Payload:
    """Payload from a config section, ``com`` and ``orientation_rpy`` as the file gives them.

    They are read in ``payload.frame`` (:func:`scenario_payload` converts them to Sigma_n).
    """
    coeffs = section.get('coefficients', {})
    rpy = np.asarray(section.get('orientation_rpy', [0.0, 0.0, 0.0]), dtype=float)
    shape = section.get('shape')
    return Payload(
        shape=Shape.parse(shape, 'payload.shape') if shape is not None else None,
        mass=section.get('nominal_mass', 0.0),
        principal_inertia=section.get('principal_inertia', [0.0, 0.0, 0.0]),
        com=section.get('com', [0.0, 0.0, 0.0]),
        rotation=pin.rpy.rpyToMatrix(*rpy),
        coefficients=tuple(coeffs.get(k, [0.0, 1.0]) for k in 'xyz'))


def scenario_payload(section: dict, system: FreeFloatingManipulator, replaced_model: bool,
                     notes: list[str]) -> Payload:
    """The scenario's payload in Sigma_n: ``com``/``orientation_rpy`` read in ``payload.frame``.

    ``frame`` is a frame rigidly attached to the last link (empty: the last link).  When the
    operator replaced the scenario's model (``robot_description``) or its end effector
    (``end_effector_frame``, which can move the last link) and the scenario's frame does not
    exist or is not fixed to the new last link, the payload is read in the new model's last
    link, and a note says so.
    """
    frame = str(section.get('frame', '') or '')
    payload = parse_payload(section)
    if frame and replaced_model:
        try:
            return system.payload_in_last_link(payload, frame)
        except ModelError as exc:
            notes.append(f'payload.frame: the scenario names {frame!r}, which this model cannot '
                         f'use ({exc}): the scenario payload is read in the last link frame '
                         f'{system.last_link_frame!r}')
            frame = ''
    return system.payload_in_last_link(payload, frame)


@dataclass(frozen=True)
class ScenarioSource:
    """Picklable recipe of a scenario: name or path, plus the operator's model overrides.

    What worker processes (process pools, dask) receive instead of a Scenario object: each
    builds its own copy once (:func:`ffsm_analysis.scenario.parallel.cached_scenario`), so a
    ``robot_description``, ``end_effector_frame`` or spacecraft mount given to a node reaches
    every worker.
    """

    scenario: str
    robot_description: str = ''
    end_effector_frame: str = ''
    spacecraft: SpacecraftSpec | None = None
    spacecraft_body: Shape | None = None        # issue #30: the node's spacecraft_body_* params

    @property
    def overrides(self) -> bool:
        """True when the node overrides anything of the scenario's model."""
        return bool(self.robot_description or self.end_effector_frame or self.spacecraft
                    or self.spacecraft_body)

    def load(self) -> Scenario:
        """Build the scenario (:func:`load_scenario`)."""
        return load_scenario(self.scenario, self.robot_description, self.end_effector_frame,
                             self.spacecraft, self.spacecraft_body)

    def __str__(self) -> str:
        extra = [k for k in ('robot_description', 'end_effector_frame', 'spacecraft',
                             'spacecraft_body') if getattr(self, k)]
        return self.scenario + (f" (+ {', '.join(extra)})" if extra else '')


@dataclass
class Scenario:
    """Everything a default request needs: the system and the task/payload/limit defaults."""

    name: str
    description: str
    system: FreeFloatingManipulator
    payload: Payload
    limits: ConstraintLimits
    search: SearchSettings
    task_defaults: dict[str, Any]
    named_configurations: dict[str, np.ndarray]
    ik: IkSettings = field(default_factory=IkSettings)
    pso: dict[str, Any] = field(default_factory=dict)
    model_file: str = ''
    limit_sources: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)     # model notes for the node log
    # Warnings about the answers themselves (a base lighter than the arm, ...): logged by the
    # nodes and copied into every result's ``warnings``.
    warnings: list[str] = field(default_factory=list)
    urdf_text: str = ''         # the URDF the model was built from (mounted); '' for DH YAML

    @cached_property
    def ee_trajectory(self) -> EeTrajectory | None:
        """Default waypoint trajectory (``task.ee_trajectory``), None for the straight line."""
        return parse_trajectory(self.task_defaults.get('ee_trajectory'))

    @property
    def ee_pose_ini(self) -> pin.SE3:
        """Default x_e_ini (without ``task.ee_pose_ini``: the first waypoint)."""
        if 'ee_pose_ini' not in self.task_defaults and self.ee_trajectory is not None:
            return self.ee_trajectory.pose(0)
        return pose_from_vector(self.task_defaults['ee_pose_ini'])

    @cached_property
    def ee_displacement(self) -> pin.SE3 | None:
        """Default goal relative to the start pose (``task.ee_displacement``), else None.

        A pose vector ``[dx, dy, dz, phi_1, phi_2, phi_3]`` (m, rad, R = Rz Ry Rx) in the
        inertial frame: goal = start position + d, rotation R_d R_0.  When given, it is the goal
        (an ``ee_pose_des``, e.g. an inherited one, is not used); exclusive with
        ``task.ee_trajectory``.
        """
        value = self.task_defaults.get('ee_displacement')
        if value is None:
            return None
        if self.task_defaults.get('ee_trajectory'):
            raise TaskError('task.ee_displacement: exclusive with task.ee_trajectory')
        try:
            return pose_from_vector(np.asarray(value, dtype=float))
        except (TypeError, ValueError) as exc:
            raise TaskError(f'task.ee_displacement: {exc}') from exc

    @property
    def ee_pose_des(self) -> pin.SE3:
        """Default x_e_des (without ``task.ee_pose_des``: the last waypoint).

        With ``task.ee_displacement``: the displacement applied to the default x_e_ini (the
        task of a configuration applies it to that configuration's own start pose).
        """
        if self.ee_displacement is not None:
            return displaced(self.ee_pose_ini, self.ee_displacement)
        if 'ee_pose_des' not in self.task_defaults and self.ee_trajectory is not None:
            return self.ee_trajectory.pose(-1)
        return pose_from_vector(self.task_defaults['ee_pose_des'])

    @property
    def base_pose_ini(self) -> pin.SE3:
        """Default x_b_ini."""
        return pose_from_vector(self.task_defaults.get('base_pose_ini', [0.0] * 6))

    @property
    def default_configuration(self) -> str:
        """Name of the default initial configuration (``task.default_configuration``; 'A')."""
        return str(self.task_defaults.get('default_configuration', 'A'))

    def configuration(self, name: str) -> np.ndarray:
        """A named initial configuration (rad)."""
        if name not in self.named_configurations:
            raise KeyError(f'task.named_configuration: unknown {name!r}; known: '
                           f'{sorted(self.named_configurations)}')
        return self.named_configurations[name].copy()

    def task(self, q_ini: np.ndarray | None = None, **overrides: Any) -> TrackingTask:
        """Default task from ``q_ini`` (default: the default named configuration)."""
        d = self.task_defaults
        if q_ini is None:
            q_ini = self.configuration(self.default_configuration)
        kw: dict[str, Any] = dict(
            q_ini=np.asarray(q_ini, dtype=float), ee_pose_des=self.ee_pose_des,
            base_pose_ini=self.base_pose_ini, total_time=float(d.get('total_time', 80.0)),
            accel_time=float(d.get('accel_time', 20.0)),
            decel_time=float(d.get('decel_time', 20.0)),
            dt=float(d.get('control_period', 0.1)),
            mode=as_mode(int(d.get('tracking_mode', 1))),
            feedback_gain=float(d.get('feedback_gain', 0.0)),
            ee_trajectory=self.ee_trajectory,
            redundancy=str(d.get('redundancy_resolution', 'min_norm')),
            redundancy_gain=float(d.get('redundancy_gain', 1.0)),
            base_control=base_control_of(d))
        kw.update(overrides)
        if ('ee_pose_des' not in overrides and self.ee_displacement is not None
                and kw['ee_trajectory'] is None):
            start = self.system.ee_pose(self.system.configuration(kw['q_ini'],
                                                                  kw['base_pose_ini']))
            kw['ee_pose_des'] = displaced(start, self.ee_displacement)
        return TrackingTask(**kw)


def resolve_model_file(name: str, scenario_dir: Path | None) -> Path:
    """Path of ``model.file``: absolute, or relative to the scenario file's folder.

    A relative name not found there is looked up in the package's ``models/`` folder.
    """
    p = Path(name)
    if p.is_absolute():
        candidates = [p]
    else:
        candidates = ([scenario_dir / p] if scenario_dir else []) + [share_dir() / 'models' / p]
    for c in candidates:
        if c.is_file():
            return c
    raise ModelError(f'model.file: no such file {name!r} (looked in '
                     f'{[str(c.parent) for c in candidates]})')


MODEL_KEYS = ('file', 'end_effector_frame', 'base_inertia_scale', 'base', 'spacecraft')
JOINT_LIMIT_KEYS = ('q_min', 'q_max', 'qdot_max', 'tau_min', 'tau_max')
PER_JOINT_KEYS = JOINT_LIMIT_KEYS + ('tol_q', 'tol_qdot', 'tol_tau')


def _base_key(key: str) -> str:
    """``qdot_max_deg_s`` -> ``qdot_max``: the quantity a (degree) limit key sets."""
    for suffix in ('_deg_s', '_deg'):
        if key.endswith(suffix):
            return key[:-len(suffix)]
    return key


@dataclass
class BuiltSystem:
    """The manipulator of a scenario's ``model`` section and what building it said."""

    system: FreeFloatingManipulator
    model_file: str                 # the model file, or 'robot_description'
    urdf_text: str = ''             # the URDF built (after mounting); '' for a DH YAML model
    notes: list[str] = field(default_factory=list)      # for the log
    warnings: list[str] = field(default_factory=list)   # for the log and every result


def _model_options(section: dict) -> tuple[SpacecraftSpec | None, float]:
    """The ``model`` section's keys checked: its spacecraft (or None) and base inertia scale."""
    unknown = sorted(set(section) - set(MODEL_KEYS))
    if unknown:
        raise ModelError(f'model.{unknown[0]}: unknown key; known: {list(MODEL_KEYS)}')
    spec = (SpacecraftSpec.parse(section['spacecraft'])
            if section.get('spacecraft') is not None else None)
    if spec is not None and section.get('base') is not None:
        raise ModelError('model.base: exclusive with model.spacecraft (which gives the '
                         "spacecraft's mass, CoM and inertia); keep one of them")
    try:
        scale = float(section.get('base_inertia_scale', 1.0))
    except (TypeError, ValueError) as exc:
        raise ModelError('model.base_inertia_scale: must be a number > 0') from exc
    if not (math.isfinite(scale) and scale > 0):
        raise ModelError('model.base_inertia_scale: must be > 0')
    return spec, scale


def _dh_system(path: Path, section: dict, spec: SpacecraftSpec | None, scale: float,
               end_effector_frame: str) -> FreeFloatingManipulator:
    """The manipulator of a DH YAML ``model.file`` (its own base; no spacecraft, one EE)."""
    if end_effector_frame:
        raise ModelError('end_effector_frame: a DH YAML model has one end-effector '
                         'frame; leave end_effector_frame empty')
    if spec is not None:
        raise ModelError('model.spacecraft: a DH YAML description has its own base '
                         '(override it with model.base); model.spacecraft mounts URDF '
                         'arms (model.file .urdf or .xacro, or robot_description)')
    desc = load_description(path)
    desc.base.inertia = desc.base.inertia * scale
    system = FreeFloatingManipulator(build_model(desc))
    apply_base_override(system, section.get('base'))
    return system


def build_system(model_section: dict, base_dir: Path | None = None,
                 end_effector_frame: str = '', robot_description: str = '') -> BuiltSystem:
    """Build the manipulator from the scenario's ``model`` section.

    Every key applies to every kind of model, or is refused with a message naming it:

    * ``file``: a DH YAML, URDF or xacro file (relative paths against ``base_dir``, the
      scenario's folder, then the package's ``models/``); a non-empty ``robot_description``
      (URDF text, as the node parameter) replaces it (noted in the log);
    * ``end_effector_frame`` (URDF): the end-effector frame; a non-empty
      ``end_effector_frame`` argument overrides it (a DH YAML model has one, ``ee``);
    * ``spacecraft`` (URDF): mount the arm on a spacecraft, :mod:`ffsm_analysis.model.mounting`
      (a :class:`SpacecraftSpec` or the YAML mapping); refused for a DH YAML model, whose
      description has its own base, and together with ``base``;
    * ``base``: ``{mass, com, inertia}`` of the free-flyer body (:func:`apply_base_override`);
    * ``base_inertia_scale``: factor on the free-flyer body's rotational inertia about its
      CoM (applied before ``base``; an explicit ``base.inertia`` replaces the scaled one).

    A URDF model without ``spacecraft`` whose free-flyer body is lighter than the arm gets a
    warning (an arm URDF's root link is not a spacecraft).
    """
    section = dict(model_section or {})
    spec, scale = _model_options(section)
    ee = end_effector_frame or str(section.get('end_effector_frame', '') or '')
    out = BuiltSystem(None, 'robot_description')  # type: ignore[arg-type]
    if robot_description.strip():
        text, source = robot_description, 'robot_description'
        if 'file' in section:
            out.notes.append(f"robot_description replaces the scenario's model.file "
                             f"{section['file']!r}")
    else:
        p = resolve_model_file(str(section.get('file', 'paper_7dof.yaml')), base_dir)
        out.model_file, source = str(p), 'model.file'
        if p.suffix in ('.yaml', '.yml'):
            out.system = _dh_system(p, section, spec, scale, end_effector_frame)
            return out
        if p.suffix not in ('.urdf', '.xacro'):
            raise ModelError(f'model.file: expected .yaml, .urdf or .xacro, got {p.name!r}')
        text = read_robot_file(p, 'model.file')
    if spec is not None:
        mounted = mount_urdf(text, spec, source)
        text = mounted.urdf
        out.warnings.extend(mounted.warnings)
        out.notes.append(
            f'{source}: mounted on a {spec.describe()}; arm {mounted.arm_mass:.6g} kg'
            + (f', massless root link {mounted.replaced!r} and its fixed joint replaced by '
               f'{mounted.mount_joint!r}' if mounted.replaced else ''))
    um = load_urdf(text, ee, source)
    out.notes.extend(um.notes)
    base = um.model.inertias[1]
    um.model.inertias[1] = pin.Inertia(base.mass, base.lever, base.inertia * scale)
    out.system = FreeFloatingManipulator(um.model, unbounded=um.unbounded,
                                         joint_types=um.joint_types)
    apply_base_override(out.system, section.get('base'))
    out.urdf_text = text
    if spec is None:
        warning = light_base_warning(out.system.model, source, root_link_name(text))
        if warning:
            out.warnings.append(warning)
    return out


def apply_base_override(system: FreeFloatingManipulator, spec: Any) -> None:
    """Spacecraft mass properties from the scenario key ``model.base`` (Section 2's base).

    ``{mass, com, inertia}``, each optional (the model's root link keeps what is not given);
    the inertia is about the base CoM in the base frame, as a 3x3 list or ixx/iyy/izz/... keys.
    """
    if spec is None:
        return
    if not isinstance(spec, dict) or not set(spec) <= {'mass', 'com', 'inertia'}:
        raise ModelError('model.base: expected a mapping with mass, com and/or inertia')
    cur = system.model.inertias[1]
    mass = float(spec.get('mass', cur.mass))
    if not (math.isfinite(mass) and mass > 0.0):
        raise ModelError(f'model.base.mass: must be finite and > 0 kg, got {mass}')
    com = np.asarray(spec.get('com', cur.lever), dtype=float)
    if com.shape != (3,) or not np.all(np.isfinite(com)):
        raise ModelError('model.base.com: expected 3 finite numbers (m)')
    inertia = (inertia_tensor(spec['inertia'], 'model.base.inertia') if 'inertia' in spec
               else cur.inertia)
    system.model.inertias[1] = pin.Inertia(mass, com, inertia)


def _check_joint_counts(cfg: dict, limits: dict, system: FreeFloatingManipulator,
                        scenario: str, model: str) -> None:
    """A scenario written for another joint count: one error naming both counts."""
    n = system.n
    found = []
    for key in ('named_configurations_deg', 'named_configurations'):
        for name, v in (cfg.get(key) or {}).items():
            if np.size(v) != n:
                found.append((f'{key}.{name}', int(np.size(v))))
    for key, v in limits.items():
        if _base_key(key) in PER_JOINT_KEYS and np.size(v) not in (1, n):
            found.append((f'limits.{key}', int(np.size(v))))
    if found:
        where, size = found[0]
        raise ModelError(f'scenario {scenario!r} is written for {size} joints ({where} has '
                         f'{size} values) but {model} has {n} joints '
                         f"({', '.join(system.joint_names)})")


def load_scenario(path: str | Path = 'paper', robot_description: str = '',
                  end_effector_frame: str = '', spacecraft: SpacecraftSpec | None = None,
                  spacecraft_body: Shape | None = None) -> Scenario:
    """Load a scenario by file path or by name (``paper``, ``variant_base_inertia``).

    A non-empty ``robot_description`` (URDF XML text, root link = base) replaces the
    scenario's model file, as a ``robot_description`` parameter does for ROS nodes; a
    non-empty ``end_effector_frame`` replaces the scenario's ``model.end_effector_frame``
    (empty everywhere: the tip link of the chain); ``spacecraft`` (the nodes' ``spacecraft_*``
    and ``mount_*`` parameters) replaces ``model.spacecraft``.  Every other ``model`` key
    applies to the robot_description model too (:func:`build_system`).

    Limit policy: a ``robot_description`` model takes its joint limits (angle, rate, torque)
    from its URDF; a *shipped* scenario's joint limits (``config/*.yaml``, e.g. the paper
    arm's 1 deg/s) never apply to it, only those set in the operator's own scenario file
    (which may ``inherit`` a shipped one) or in a request.  Geometry: :func:`attach_geometry`.
    """
    cfg = load_config_dict(path)
    name = str(cfg.get('scenario', Path(cfg['_path']).stem))
    model_section = dict(cfg.get('model') or {})
    if spacecraft is not None:
        model_section['spacecraft'] = spacecraft
    built = build_system(model_section, Path(cfg['_path']).parent, end_effector_frame,
                         robot_description)
    system, notes = built.system, built.notes
    if spacecraft is not None and (cfg.get('model') or {}).get('spacecraft') is not None:
        notes.append("the spacecraft_* parameters replace the scenario's model.spacecraft")
    n = system.n
    limits_section = _limits_section(cfg, name, robot_description, notes)
    _check_joint_counts(cfg, limits_section, system, name,
                        'robot_description' if robot_description.strip()
                        else f'the model ({Path(built.model_file).name})')
    named = _named_configurations(cfg)
    s = cfg.get('search', {})
    sc = Scenario(
        name=name, description=str(cfg.get('description', '')).strip(), system=system,
        payload=scenario_payload(cfg.get('payload', {}), system,
                                 bool(robot_description.strip() or end_effector_frame), notes),
        limits=parse_limits(limits_section, n, system),
        search=SearchSettings(float(s.get('initial_step', 0.02)),
                              int(s.get('max_refinements', 15)),
                              float(s.get('lambda_upper', 1.0))).validated(),
        task_defaults=dict(cfg.get('task', {})), named_configurations=named,
        ik=IkSettings.from_dict(cfg.get('ik')), pso=dict(cfg.get('pso', {})), notes=notes,
        model_file=built.model_file, limit_sources=limit_sources(limits_section, system),
        warnings=built.warnings + limit_warnings(
            limits_section, Path(built.model_file).name == PAPER_MODEL
            and not robot_description.strip(), _shipped_keys(cfg, limits_section,
                                                             robot_description)),
        urdf_text=built.urdf_text)
    attach_geometry(sc, cfg.get('geometry'), Path(cfg['_path']).parent, spacecraft_body)
    return sc


def _limits_section(cfg: dict, name: str, robot_description: str,
                    notes: list[str]) -> dict[str, Any]:
    """The scenario's ``limits`` section as it applies (the shipped-scenario policy), checked.

    A ``robot_description`` model drops the joint limits a *shipped* scenario set for its own
    robot (noted); angle keys in radians must be plausible radians (:func:`check_angle_units`).
    """
    limits_section = dict(cfg.get('limits') or {})
    if robot_description.strip():
        origins = cfg.get('_limit_origins', {})
        shipped = [k for k in limits_section if _base_key(k) in JOINT_LIMIT_KEYS
                   and is_shipped_scenario(origins.get(k, cfg['_path']))]
        for k in shipped:
            del limits_section[k]
        if shipped:
            notes.append(f"limits: the shipped scenario {name!r} sets {shipped} for its own "
                         'robot; robot_description takes its joint limits from its URDF (your '
                         'own scenario file or the request may override them)')
    check_angle_units(limits_section)
    return limits_section


def _named_configurations(cfg: dict) -> dict[str, np.ndarray]:
    """``named_configurations`` (rad, refused outside [-2 pi, 2 pi]) and ``..._deg``."""
    for key, v in (cfg.get('named_configurations') or {}).items():
        if np.any(np.abs(np.asarray(v, dtype=float)) > 2.0 * math.pi):
            raise LimitsError(f'named_configurations.{key}: outside [-2 pi, 2 pi] rad; in '
                              'degrees? use named_configurations_deg')
    named = {k: np.radians(np.asarray(v, dtype=float))
             for k, v in (cfg.get('named_configurations_deg') or {}).items()}
    named.update({k: np.asarray(v, dtype=float)
                  for k, v in (cfg.get('named_configurations') or {}).items()})
    return named


def attach_geometry(sc: Scenario, section: Any, base_dir: Path,
                    spacecraft_body: Shape | None = None) -> None:
    """Build the scenario system's collision scene (issue #30) and note what it is made of.

    From the ``geometry`` section (:class:`GeometrySpec`), the URDF's ``<collision>`` elements
    and ``payload.shape``; ``spacecraft_body`` (the nodes' ``spacecraft_body_*`` parameters)
    replaces ``geometry.spacecraft``.  Malformed task poses fail here too (at load time).
    """
    _ = sc.ee_trajectory, sc.ee_displacement
    spec = GeometrySpec.parse(section, base_dir)
    if spacecraft_body is not None:
        if spec.spacecraft:
            sc.notes.append("the spacecraft_body_* parameters replace the scenario's "
                            'geometry.spacecraft')
        spec = spec.with_spacecraft(spacecraft_body)
    try:
        scene = build_scene(sc.system, spec, sc.urdf_text, base_dir)
    except GeometryError as exc:
        # Only the clearance constraint and the geometry outputs need the scene: they refuse
        # with this message; everything else works as without geometry.
        sc.system.geometry_error = str(exc)
        sc.notes.append(f'collision geometry unavailable (the clearance constraint is '
                        f'refused): {exc}')
        return
    sc.system.geometry = scene
    # Logged (answers without clearance hold).  A DH model has no collision elements by
    # definition: its capsules are the documented default, listed by describe_robot.
    sc.notes.extend(scene.notes + scene.warnings if sc.urdf_text else
                    [w for w in scene.warnings if 'meshes not found' in w])
