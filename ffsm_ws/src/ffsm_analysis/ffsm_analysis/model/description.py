"""Robot model input: DH/YAML description or URDF, built into a Pinocchio free-flyer model.

The system of the paper (Section 2, Fig. 1) is a free-floating base, an n-joint revolute arm and
a payload fused with the last link.  The Pinocchio model has a ``JointModelFreeFlyer`` root joint
named ``base`` carrying the base inertia, then n revolute joints.  Conventions (``models/*.yaml``):

* kinematics: standard DH, ``T_i = Rz(theta_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``;
* joint i's Pinocchio frame is the *joint frame* ``F_i = T_{i-1} Rz(theta_i + offset_i)``;
* link inertial data are given either in F_i (``inertial_frame: joint``) or in the distal DH frame
  T_i (``inertial_frame: dh``);
* the end-effector frame is ``T_n`` times an optional fixed offset, an operational frame ``ee``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from ffsm_analysis.model.errors import InputError

BASE_JOINT = 'base'
EE_FRAME = 'ee'
EE_LINK = 'ee_link'       # Sigma_E's link in the URDF of a DH description


class ModelError(InputError):
    """Invalid robot description; the message names the offending field."""


def _finite_array(value: Any, shape: tuple[int, ...], field_name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f'{field_name}: expected numbers, got {value!r}') from exc
    if arr.shape != shape:
        raise ModelError(f'{field_name}: expected shape {shape}, got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ModelError(f'{field_name}: must be finite (got NaN or inf)')
    return arr


def _finite(value: Any, field_name: str) -> float:
    return float(_finite_array(value, (), field_name))


def inertia_tensor(value: Any, field_name: str) -> np.ndarray:
    """Parse an inertia tensor given as a 3x3 list or as ixx/iyy/izz/ixy/iyz/izx entries."""
    if isinstance(value, dict):
        missing = {'ixx', 'iyy', 'izz'} - set(value)
        if missing:
            raise ModelError(f'{field_name}: missing {sorted(missing)}')
        g = {k: _finite(value.get(k, 0.0), f'{field_name}.{k}')
             for k in ('ixx', 'iyy', 'izz', 'ixy', 'iyz', 'izx')}
        mat = np.array([[g['ixx'], g['ixy'], g['izx']],
                        [g['ixy'], g['iyy'], g['iyz']],
                        [g['izx'], g['iyz'], g['izz']]])
    else:
        mat = _finite_array(value, (3, 3), field_name)
    check_inertia(mat, field_name)
    return mat


def check_inertia(mat: np.ndarray, field_name: str) -> None:
    """Require a symmetric positive-definite tensor satisfying the triangle inequality."""
    if not np.allclose(mat, mat.T, rtol=1e-9, atol=1e-12):
        raise ModelError(f'{field_name}: inertia tensor must be symmetric')
    eig = np.linalg.eigvalsh(mat)
    if eig[0] <= 0.0:
        raise ModelError(f'{field_name}: inertia tensor must be positive definite '
                         f'(principal moments {eig.tolist()})')
    tol = 1e-9 * eig[-1]
    if eig[0] + eig[1] < eig[2] - tol:
        raise ModelError(f'{field_name}: principal moments {eig.tolist()} violate the triangle '
                         'inequality (not a physical rigid body)')


def _positive(value: Any, field_name: str) -> float:
    v = _finite(value, field_name)
    if v <= 0.0:
        raise ModelError(f'{field_name}: must be > 0, got {v}')
    return v


def _pose(spec: dict | None, field_name: str) -> pin.SE3:
    spec = spec or {}
    xyz = _finite_array(spec.get('xyz', [0.0, 0.0, 0.0]), (3,), f'{field_name}.xyz')
    if 'rpy' in spec:
        rpy = _finite_array(spec['rpy'], (3,), f'{field_name}.rpy')
    else:
        rpy = np.deg2rad(_finite_array(spec.get('rpy_deg', [0.0, 0.0, 0.0]), (3,),
                                       f'{field_name}.rpy_deg'))
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


@dataclass
class LinkInertial:
    """Mass (kg), centre of mass (m) and inertia about the CoM (kg m^2) of one body."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def to_pin(self) -> pin.Inertia:
        """Return the Pinocchio spatial inertia."""
        return pin.Inertia(self.mass, self.com, self.inertia)

    @classmethod
    def parse(cls, spec: Any, field_name: str) -> LinkInertial:
        """Validate a ``{mass, com, inertia}`` mapping."""
        if not isinstance(spec, dict):
            raise ModelError(f'{field_name}: expected a mapping with mass, com, inertia')
        for key in ('mass', 'inertia'):
            if key not in spec:
                raise ModelError(f'{field_name}.{key}: missing')
        return cls(_positive(spec['mass'], f'{field_name}.mass'),
                   _finite_array(spec.get('com', [0.0, 0.0, 0.0]), (3,), f'{field_name}.com'),
                   inertia_tensor(spec['inertia'], f'{field_name}.inertia'))


@dataclass
class JointSpec:
    """One revolute joint: standard DH row, limits (SI) and the inertial data of its link."""

    name: str
    d: float
    a: float
    alpha: float
    theta_offset: float
    lower: float
    upper: float
    velocity: float
    effort: float
    link: LinkInertial


@dataclass
class RobotDescription:
    """A free-floating manipulator described by a DH table (see module docstring)."""

    name: str
    base: LinkInertial
    mount: pin.SE3
    joints: list[JointSpec]
    ee_offset: pin.SE3 = field(default_factory=pin.SE3.Identity)
    inertial_frame: str = 'joint'

    @property
    def n(self) -> int:
        """Number of arm joints."""
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        """Arm joint names in chain order."""
        return [j.name for j in self.joints]

    @staticmethod
    def dh_transform(joint: JointSpec, theta: float = 0.0) -> pin.SE3:
        """Standard DH transform ``Rz(theta + offset) Tz(d) Tx(a) Rx(alpha)``."""
        return _rz(theta + joint.theta_offset) * _distal(joint)

    def joint_placements(self) -> list[pin.SE3]:
        """Placement of each joint frame F_i in its parent joint frame (i = 1: base frame)."""
        out = []
        for i, j in enumerate(self.joints):
            parent = self.mount if i == 0 else _distal(self.joints[i - 1])
            out.append(parent * _rz(j.theta_offset))
        return out

    def link_inertia_placement(self, i: int) -> pin.SE3:
        """Placement, in joint frame F_i, of the frame the link's inertial data refer to."""
        return pin.SE3.Identity() if self.inertial_frame == 'joint' else _distal(self.joints[i])

    def ee_placement(self) -> pin.SE3:
        """Placement of Sigma_E in the last joint frame F_n."""
        return _distal(self.joints[-1]) * self.ee_offset


def _rz(theta: float) -> pin.SE3:
    c, s = math.cos(theta), math.sin(theta)
    return pin.SE3(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.zeros(3))


def _distal(j: JointSpec) -> pin.SE3:
    """``Tz(d) Tx(a) Rx(alpha)``: from joint frame F_i to the distal DH frame T_i."""
    c, s = math.cos(j.alpha), math.sin(j.alpha)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return pin.SE3(rot, np.array([j.a, 0.0, j.d]))


def parse_description(spec: Any) -> RobotDescription:
    """Validate a YAML-loaded mapping into a :class:`RobotDescription`."""
    if not isinstance(spec, dict):
        raise ModelError('model: expected a mapping at the top level')
    conv = spec.get('dh_convention', 'standard')
    if conv != 'standard':
        raise ModelError(f"dh_convention: only 'standard' is supported, got {conv!r}")
    inertial_frame = spec.get('inertial_frame', 'joint')
    if inertial_frame not in ('joint', 'dh'):
        raise ModelError(f"inertial_frame: expected 'joint' or 'dh', got {inertial_frame!r}")
    if 'base' not in spec:
        raise ModelError('base: missing')
    base = LinkInertial.parse(spec['base'], 'base')
    joints_spec = spec.get('joints')
    if not isinstance(joints_spec, list) or not joints_spec:
        raise ModelError('joints: expected a non-empty list')
    joints = []
    for i, js in enumerate(joints_spec):
        fn = f'joints[{i}]'
        if not isinstance(js, dict):
            raise ModelError(f'{fn}: expected a mapping')
        dh = js.get('dh')
        if not isinstance(dh, dict):
            raise ModelError(f'{fn}.dh: missing DH row (d, a, alpha_deg, theta_offset_deg)')
        lim = js.get('limits', {})
        if not isinstance(lim, dict):
            raise ModelError(f'{fn}.limits: expected a mapping')

        def angle(d: dict, key: str, default: float, fname: str) -> float:
            if key in d:
                return _finite(d[key], f'{fname}.{key}')
            return math.radians(_finite(d.get(key + '_deg', default), f'{fname}.{key}_deg'))

        lower = angle(lim, 'lower', -180.0, f'{fn}.limits')
        upper = angle(lim, 'upper', 180.0, f'{fn}.limits')
        if not lower < upper:
            raise ModelError(f'{fn}.limits: lower ({lower}) must be < upper ({upper})')
        if 'velocity' in lim:
            vel = _positive(lim['velocity'], f'{fn}.limits.velocity')
        else:
            vel = math.radians(_positive(lim.get('velocity_deg_s', 1e6),
                                         f'{fn}.limits.velocity_deg_s'))
        joints.append(JointSpec(
            name=str(js.get('name', f'joint{i + 1}')),
            d=_finite(dh.get('d', 0.0), f'{fn}.dh.d'),
            a=_finite(dh.get('a', 0.0), f'{fn}.dh.a'),
            alpha=angle(dh, 'alpha', 0.0, f'{fn}.dh'),
            theta_offset=angle(dh, 'theta_offset', 0.0, f'{fn}.dh'),
            lower=lower, upper=upper, velocity=vel,
            effort=_positive(lim.get('effort', 1e9), f'{fn}.limits.effort'),
            link=LinkInertial.parse(js.get('link'), f'{fn}.link')))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise ModelError(f'joints: names must be unique, got {names}')
    return RobotDescription(
        name=str(spec.get('name', 'ffsm')), base=base,
        mount=_pose(spec.get('mount'), 'mount'), joints=joints,
        ee_offset=_pose(spec.get('end_effector'), 'end_effector'),
        inertial_frame=inertial_frame)


def load_description(path: str | Path) -> RobotDescription:
    """Load and validate a YAML robot description file."""
    with open(path, encoding='utf-8') as f:
        return parse_description(yaml.safe_load(f))


def make_frame(name: str, joint: int, placement: pin.SE3, ftype: pin.FrameType) -> pin.Frame:
    """A frame on ``joint``; works with Pinocchio 4 and with 2.x/3.x (explicit parent frame)."""
    try:
        return pin.Frame(name, joint, placement, ftype)
    except Exception:  # noqa: BLE001 - Boost.Python signature mismatch on older Pinocchio
        return pin.Frame(name, joint, 0, placement, ftype)


def build_model(desc: RobotDescription) -> pin.Model:
    """Build the Pinocchio model: free-flyer base, revolute (RZ) arm joints, ``ee`` frame."""
    model = pin.Model()
    model.name = desc.name
    parent = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), BASE_JOINT)
    model.appendBodyToJoint(parent, desc.base.to_pin(), pin.SE3.Identity())
    model.addFrame(make_frame('base_link', parent, pin.SE3.Identity(), pin.FrameType.BODY))
    for i, (j, placement) in enumerate(zip(desc.joints, desc.joint_placements(), strict=False)):
        parent = model.addJoint(
            parent, pin.JointModelRZ(), placement, j.name,
            np.array([j.effort]), np.array([j.velocity]),
            np.array([j.lower]), np.array([j.upper]))
        model.appendBodyToJoint(parent, desc.link_inertia_placement(i).act(j.link.to_pin()),
                                pin.SE3.Identity())
        model.addFrame(make_frame(f'link{i + 1}', parent, pin.SE3.Identity(),
                                  pin.FrameType.BODY))
    model.addFrame(make_frame(EE_FRAME, parent, desc.ee_placement(), pin.FrameType.OP_FRAME))
    # The link of Sigma_E as description_to_urdf writes it, so that the frames of this model
    # are the URDF's links (TF, RViz, payload frames).
    model.addFrame(make_frame(EE_LINK, parent, desc.ee_placement(), pin.FrameType.BODY))
    model.gravity = pin.Motion.Zero()
    return model


def _origin_xml(m: pin.SE3) -> str:
    xyz = ' '.join(f'{v:.17g}' for v in m.translation)
    rpy = ' '.join(f'{v:.17g}' for v in pin.rpy.matrixToRpy(m.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _inertial_xml(inertia: pin.Inertia) -> str:
    i = inertia.inertia
    return (f'    <inertial>\n      {_origin_xml(pin.SE3(np.eye(3), inertia.lever))}\n'
            f'      <mass value="{inertia.mass:.17g}"/>\n'
            f'      <inertia ixx="{i[0, 0]:.17g}" ixy="{i[0, 1]:.17g}" ixz="{i[0, 2]:.17g}" '
            f'iyy="{i[1, 1]:.17g}" iyz="{i[1, 2]:.17g}" izz="{i[2, 2]:.17g}"/>\n'
            '    </inertial>\n')


def description_to_urdf(desc: RobotDescription) -> str:
    """Serialize a description as URDF (root link = spacecraft base, ``ee_link`` = Sigma_E)."""
    out = ['<?xml version="1.0"?>',
           f'<!-- Generated from the DH description "{desc.name}" by '
           'ffsm_analysis.model.description. -->',
           f'<robot name="{desc.name}">',
           f'  <link name="base_link">\n{_inertial_xml(desc.base.to_pin())}  </link>']
    parent = 'base_link'
    for i, (j, placement) in enumerate(zip(desc.joints, desc.joint_placements(), strict=False)):
        link = f'link{i + 1}'
        inertia = desc.link_inertia_placement(i).act(j.link.to_pin())
        out.append(f'  <joint name="{j.name}" type="revolute">\n'
                   f'    <parent link="{parent}"/>\n    <child link="{link}"/>\n'
                   f'    {_origin_xml(placement)}\n    <axis xyz="0 0 1"/>\n'
                   f'    <limit lower="{j.lower:.17g}" upper="{j.upper:.17g}" '
                   f'velocity="{j.velocity:.17g}" effort="{j.effort:.17g}"/>\n  </joint>')
        out.append(f'  <link name="{link}">\n{_inertial_xml(inertia)}  </link>')
        parent = link
    out.append(f'  <joint name="ee_joint" type="fixed">\n    <parent link="{parent}"/>\n'
               f'    <child link="{EE_LINK}"/>\n    {_origin_xml(desc.ee_placement())}\n'
               '  </joint>')
    out.append(f'  <link name="{EE_LINK}"/>')
    out.append('</robot>\n')
    return '\n'.join(out)


MAX_MAGNITUDE = 1e12     # kg, kg m^2: larger values are unit errors, not spacecraft


def check_model_inertias(model: pin.Model, source: str) -> None:
    """Every body of ``model`` must be a physical rigid body (after fixed joints are merged).

    Finite mass in [0, MAX_MAGNITUDE] kg, a symmetric positive semi-definite inertia that
    satisfies the triangle inequality; the base and the last body (which carries the payload)
    need a positive mass and a positive-definite inertia; a massless body must have no inertia.
    """
    last = model.njoints - 1
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        name = model.names[j]
        what = f'{source}: body of joint {name!r}'
        m, mat = float(inertia.mass), np.asarray(inertia.inertia, dtype=float)
        if not (math.isfinite(m) and np.all(np.isfinite(mat)) and np.all(np.isfinite(
                inertia.lever))):
            raise ModelError(f'{what}: mass, centre of mass and inertia must be finite')
        if not 0.0 <= m <= MAX_MAGNITUDE or np.max(np.abs(mat)) > MAX_MAGNITUDE:
            raise ModelError(f'{what}: mass {m:.6g} kg or inertia outside [0, '
                             f'{MAX_MAGNITUDE:.0e}]')
        if j in (1, last):
            if m <= 0.0:
                role = 'the base' if j == 1 else 'the last link (it carries the payload)'
                raise ModelError(f'{what}: {role} needs a mass > 0, got {m:.6g} kg')
            check_inertia(mat, f'{what} inertia')
        elif m == 0.0:
            if np.any(mat != 0.0):
                raise ModelError(f'{what}: massless body with non-zero inertia')
        else:
            eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
            if not np.allclose(mat, mat.T, rtol=1e-9, atol=1e-12) or eig[0] < -1e-12 * max(
                    eig[-1], 1.0) or eig[0] + eig[1] < eig[2] * (1 - 1e-9) - 1e-12:
                raise ModelError(f'{what} inertia: not a physical rigid body (principal '
                                 f'moments {eig.tolist()})')


PLACEHOLDER_POSITION = 1e6    # rad: |limit| at or above this means "no position limit"
PLACEHOLDER_RATE_EFFORT = 1e8  # rad/s, N m: at or above this means "no limit"


@dataclass
class UrdfModel:
    """A URDF built for ffsm: the model, which joints are unbounded, and what was normalized."""

    model: pin.Model
    unbounded: np.ndarray                        # (n,) bool: continuous or placeholder limits
    notes: list[str] = field(default_factory=list)   # warnings for the log
    joint_types: list[str] = field(default_factory=list)  # URDF type per arm joint


def _leaf_links(root: Any) -> list[str]:
    parents = {j.find('parent').get('link') for j in root.iter('joint')
               if j.find('parent') is not None}
    return [lk.get('name') for lk in root.iter('link') if lk.get('name') not in parents]


RESERVED_NAMES = {EE_FRAME: 'the analysis end-effector frame', BASE_JOINT: 'the free-flyer joint'}


def _numbers(text: str | None, count: int) -> list[float] | None:
    try:
        vals = [float(v) for v in (text or '').split()]
    except ValueError:
        return None
    return vals if len(vals) == count else None


def check_urdf_values(root: object, source: str) -> None:
    """Numbers a parser would read as NaN or 0 are refused, each with one line (issue #25).

    Every ``<inertial>`` (mass, origin, the six inertia values) must be finite, every moving
    joint's ``<axis>`` finite and non-zero, and no link or joint may take a name the analysis
    gives its own frames (a link or joint ``ee``, a joint ``base``): Pinocchio would otherwise
    make a NaN link massless, accept a zero axis, or fail on a duplicate frame with a traceback.
    """
    for link in root.iter('link'):
        name = link.get('name', '')
        if name == EE_FRAME:
            raise ModelError(f'{source}: link {name!r}: the name is reserved for '
                             f'{RESERVED_NAMES[name]}; rename the link')
        inertial = link.find('inertial')
        if inertial is None:
            continue
        where = f'{source}: link {name!r} <inertial>'
        mass = inertial.find('mass')
        if mass is None or not _finite_text(mass.get('value')):
            raise ModelError(f'{where}: <mass value> must be a finite number, got '
                             f'{None if mass is None else mass.get("value")!r}')
        origin = inertial.find('origin')
        if origin is not None:
            for key in ('xyz', 'rpy'):
                if origin.get(key) is not None and not _all_finite(origin.get(key), 3):
                    raise ModelError(f'{where}: <origin {key}> must be 3 finite numbers, got '
                                     f'{origin.get(key)!r}')
        tensor = inertial.find('inertia')
        for key in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz'):
            if tensor is not None and not _finite_text(tensor.get(key, '0')):
                raise ModelError(f'{where}: <inertia {key}> must be a finite number, got '
                                 f'{tensor.get(key)!r}')
    for joint in root.iter('joint'):
        name = joint.get('name', '')
        if name in RESERVED_NAMES:
            raise ModelError(f'{source}: joint {name!r}: the name is reserved for '
                             f'{RESERVED_NAMES[name]}; rename the joint')
        if joint.get('type') in ('revolute', 'continuous', 'prismatic'):
            axis = joint.find('axis')
            vals = _numbers(axis.get('xyz') if axis is not None else '1 0 0', 3)
            if vals is None or not all(math.isfinite(v) for v in vals) or math.hypot(
                    *vals) < 1e-9:
                raise ModelError(f'{source}: joint {name!r} <axis xyz>: must be 3 finite '
                                 f'numbers, not all zero, got '
                                 f'{None if axis is None else axis.get("xyz")!r}')


def _finite_text(text: str | None) -> bool:
    vals = _numbers(text, 1)
    return vals is not None and math.isfinite(vals[0])


def _all_finite(text: str | None, count: int) -> bool:
    vals = _numbers(text, count)
    return vals is not None and all(math.isfinite(v) for v in vals)


def normalize_urdf(text: str, source: str) -> tuple[str, dict[str, str], list[str], str]:
    """Rewrite a URDF so that every arm joint is one coordinate (Pinocchio nq = nv = 1).

    ``continuous`` joints and revolute joints with placeholder limits (|limit| >= 1e6 rad)
    become revolute joints with limits [-pi, pi], used only as the IK wrap range and the PSO
    bounds (a revolute joint with an unbounded angle coordinate has the same dynamics as a
    continuous one; the joint-angle constraint is off for them).  Returns the text, the
    unbounded joints (name -> reason), notes for the log, and the tip link (the single leaf
    link, '' if ambiguous).
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f'{source}: not valid URDF XML: {exc}') from exc
    if root.tag != 'robot':
        raise ModelError(f'{source}: the root element must be <robot>, got <{root.tag}>')
    check_urdf_values(root, source)
    unbounded: dict[str, str] = {}
    notes: list[str] = []
    for j in root.iter('joint'):
        kind, name = j.get('type'), j.get('name')
        lim = j.find('limit')
        if kind == 'continuous':
            unbounded[name] = 'continuous'
        elif kind == 'revolute' and lim is not None:
            lo, hi = float(lim.get('lower', 0.0)), float(lim.get('upper', 0.0))
            if max(abs(lo), abs(hi)) >= PLACEHOLDER_POSITION:
                unbounded[name] = f'placeholder position limits [{lo:g}, {hi:g}]'
        else:
            continue
        if lim is None:
            lim = ET.SubElement(j, 'limit', velocity='0', effort='0')
        for key in ('velocity', 'effort'):
            v = float(lim.get(key, 0.0))
            if v >= PLACEHOLDER_RATE_EFFORT:
                notes.append(f"{source}: joint '{name}' {key} limit {v:g} is a placeholder: "
                             'treated as unbounded')
        if name in unbounded:
            j.set('type', 'revolute')
            lim.set('lower', repr(-math.pi))
            lim.set('upper', repr(math.pi))
            notes.append(f"{source}: joint '{name}' ({unbounded[name]}) is unbounded: no "
                         'joint-angle constraint, IK wrap and PSO bounds [-pi, pi]')
    leaves = _leaf_links(root)
    return ET.tostring(root, encoding='unicode'), unbounded, notes, (
        leaves[0] if len(leaves) == 1 else '')


def load_urdf(urdf: str | Path, ee_frame: str = '', source: str = 'robot_description'
              ) -> UrdfModel:
    """Load a URDF (root link = base) with a free-flyer root joint; add the ``ee`` frame.

    ``urdf`` is a file path or the XML text itself (as in a ``robot_description`` parameter);
    ``source`` names it in errors (``robot_description`` or ``model.file``).  Revolute,
    continuous and prismatic joints are accepted (fixed joints are merged by Pinocchio);
    ``ee_frame`` empty selects the tip link of the chain when there is exactly one.
    """
    text = str(urdf)
    if not text.lstrip().startswith('<'):
        if not Path(text).is_file():
            raise ModelError(f'{source}: no such URDF file {text!r}')
        text = Path(text).read_text(encoding='utf-8')
    text, unbounded, notes, tip = normalize_urdf(text, source)
    try:
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    except Exception as exc:  # noqa: BLE001 - Pinocchio's parser raises plain RuntimeErrors
        raise ModelError(f'{source}: Pinocchio cannot build the URDF: {exc}') from exc
    model.names[1] = BASE_JOINT
    for jid in range(2, model.njoints):
        if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
            raise ModelError(f'{source}: joint {model.names[jid]!r} '
                             f'({model.joints[jid].shortname()}) is not a 1-DOF joint')
    links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    name = ee_frame or tip
    if not name:
        raise ModelError(f'end_effector_frame: the chain has no single tip link; choose one of '
                         f'{links}')
    if not model.existFrame(name):
        raise ModelError(f'end_effector_frame: {source} has no frame {name!r}; available: '
                         f'{links}')
    f = model.frames[model.getFrameId(name)]
    if f.parentJoint <= 1:
        raise ModelError(f'end_effector_frame: {name!r} does not move with the arm (it is '
                         f"{'the inertial frame' if f.parentJoint == 0 else 'on the base'}); "
                         f'choose a frame of the arm, e.g. {tip or links[-1]!r}')
    model.addFrame(make_frame(EE_FRAME, f.parentJoint, f.placement, pin.FrameType.OP_FRAME))
    check_model_inertias(model, source)
    model.gravity = pin.Motion.Zero()
    mask = np.array([model.names[j] in unbounded for j in range(2, model.njoints)], dtype=bool)
    types = ['continuous' if unbounded.get(model.names[j]) == 'continuous'
             else 'prismatic' if model.joints[j].shortname().startswith('JointModelP')
             else 'revolute' for j in range(2, model.njoints)]
    return UrdfModel(model, mask, notes, types)


def build_model_from_urdf(urdf: str | Path, ee_frame: str = '',
                          source: str = 'robot_description') -> pin.Model:
    """:func:`load_urdf` returning the Pinocchio model only."""
    return load_urdf(urdf, ee_frame, source).model


def load_model(path: str | Path) -> pin.Model:
    """Build a model from a ``.yaml`` DH description or a ``.urdf`` file."""
    p = Path(path)
    if p.suffix in ('.yaml', '.yml'):
        return build_model(load_description(p))
    if p.suffix == '.urdf':
        return build_model_from_urdf(p)
    raise ModelError(f'model file: expected .yaml or .urdf, got {str(p)!r}')


def main(argv: list[str] | None = None) -> int:
    """Write the URDF of a YAML description (``python -m ffsm_analysis.model.description``).

    Arguments: ``in.yaml out.urdf``.
    """
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument('yaml_file')
    ap.add_argument('urdf_file')
    args = ap.parse_args(argv)
    Path(args.urdf_file).write_text(description_to_urdf(load_description(args.yaml_file)),
                                    encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
