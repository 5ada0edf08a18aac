"""Mounting an arm on a spacecraft: a floating-base URDF from an arm URDF and a spacecraft spec.

The system of the paper (Section 2, Fig. 1) is a free-floating *base* carrying the arm.  Arm
URDFs are usually written for a fixed mount: their root link is a flange, a pedestal or a
massless ``world`` link.  :func:`mount_urdf` puts such an arm on a spacecraft, as data:

* a new root link (``spacecraft``) carries the spacecraft's mass, CoM and inertia (about the
  CoM, spacecraft axes); it becomes the free-flyer base of the Pinocchio model (its frame is the
  base frame of the paper, its pose the base pose ``x_b``);
* a fixed joint ``spacecraft_mount`` places the arm's root link frame at the mount pose
  ``(mount_xyz, mount_rpy)`` in the spacecraft frame (URDF convention: ``R = Rz(yaw) Ry(pitch)
  Rx(roll)`` for ``mount_rpy = [roll, pitch, yaw]``, i.e. fixed axes x, y, z);
* **a massless root link joined by one fixed joint to the next link is replaced** (as in
  space-ros' Canadarm2: a massless ``world`` + the fixed ``world_joint`` + the 244 kg
  ``Base_SSRMS``): the root link and its fixed joint go, and ``spacecraft_mount`` joins the
  spacecraft to that joint's child with the origin ``mount * origin(fixed joint)``.  So the
  fixed joint's offset is *kept*: the mount pose is always the pose of the arm URDF's root link
  frame (``world``, 2 m below ``Base_SSRMS`` for Canadarm2), whether that link is replaced or
  not.  The child keeps its own mass: it is part of the arm's fixed mount structure, counted in
  the arm's mass, not in the spacecraft's (the rigid-body dynamics merge it with the spacecraft
  body either way, as Pinocchio merges every fixed joint).

Nothing else of the arm URDF changes (limits, masses, ros2_control and gazebo tags, meshes).
ROS-free; ``.xacro`` files are expanded with the ``xacro`` package (:func:`read_robot_file`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.description import MAX_MAGNITUDE, ModelError, check_inertia

SPACECRAFT_LINK = 'spacecraft'
MOUNT_JOINT = 'spacecraft_mount'
# Names in error messages: scenario keys (model.spacecraft.*) or node parameters.
YAML_NAMES = {k: f'model.spacecraft.{k}'
              for k in ('mass', 'com', 'inertia', 'mount_xyz', 'mount_rpy')}
PARAMETER_NAMES = {'mass': 'spacecraft_mass', 'com': 'spacecraft_com',
                   'inertia': 'spacecraft_inertia', 'mount_xyz': 'mount_xyz',
                   'mount_rpy': 'mount_rpy'}
YAML_KEYS = ('mass', 'com', 'inertia', 'mount_xyz', 'mount_rpy', 'mount_rpy_deg')
# Where an angle given in radians has a degree form (issue #35 F6: degrees taken as radians).
DEGREE_ALTERNATIVE = {'--mount-rpy': '--mount-rpy-deg',
                      'mount_rpy': 'a value in radians (degrees * pi / 180)'}


def check_radians(values: Any, name: str, alternative: str,
                  bound: float = 2.0 * math.pi) -> None:
    """Refuse angles outside [-bound, bound] rad: degrees taken as radians (``alternative``)."""
    arr = np.asarray(values, dtype=float)
    bad = arr[np.isfinite(arr) & (np.abs(arr) > bound)]
    if bad.size:
        raise ModelError(f'{name}: {bad[0]:g} rad is outside [-{bound / math.pi:g} pi, '
                         f'{bound / math.pi:g} pi]; in degrees? use {alternative}')


def _numbers(value: Any, sizes: tuple[int, ...], name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise ModelError(f'{name}: expected numbers, got {value!r}') from exc
    if arr.size not in sizes:
        raise ModelError(f'{name}: expected {" or ".join(map(str, sizes))} values, got '
                         f'{arr.size}')
    if not np.all(np.isfinite(arr)):
        raise ModelError(f'{name}: must be finite (got NaN or inf)')
    return arr


def inertia_from_values(value: Any, name: str) -> np.ndarray:
    """3x3 inertia from 3 principal moments, 9 values (row-major), a 3x3 list or ixx.. keys.

    Validated: symmetric, positive definite, principal moments satisfying the triangle
    inequality, entries at most ``MAX_MAGNITUDE``.
    """
    if isinstance(value, dict):
        unknown = set(value) - {'ixx', 'iyy', 'izz', 'ixy', 'iyz', 'izx', 'ixz'}
        missing = {'ixx', 'iyy', 'izz'} - set(value)
        if unknown or missing:
            raise ModelError(f'{name}: expected ixx, iyy, izz (and optionally ixy, iyz, izx); '
                             f'missing {sorted(missing)}, unknown {sorted(unknown)}')
        g = {k: float(_numbers(value.get(k, 0.0), (1,), f'{name}.{k}')[0])
             for k in ('ixx', 'iyy', 'izz', 'ixy', 'iyz')}
        g['izx'] = float(_numbers(value.get('izx', value.get('ixz', 0.0)), (1,),
                                  f'{name}.izx')[0])
        mat = np.array([[g['ixx'], g['ixy'], g['izx']], [g['ixy'], g['iyy'], g['iyz']],
                        [g['izx'], g['iyz'], g['izz']]])
    else:
        arr = _numbers(value, (3, 9), name)
        mat = np.diag(arr) if arr.size == 3 else arr.reshape(3, 3)
    if np.max(np.abs(mat)) > MAX_MAGNITUDE:
        raise ModelError(f'{name}: entries above {MAX_MAGNITUDE:.0e} kg m^2 (a unit error?)')
    check_inertia(mat, name)
    return mat


@dataclass(frozen=True)
class SpacecraftSpec:
    """A spacecraft and where the arm sits on it (SI, radians; hashable and picklable).

    ``inertia``: 9 entries (row-major) of the inertia about the spacecraft's CoM, spacecraft
    axes [kg m^2]; ``com`` [m], ``mount_xyz`` [m] and ``mount_rpy`` [rad] in the spacecraft
    frame; the mount is the pose of the arm URDF's root link frame (see the module docstring).
    Build it with :meth:`validated`, :meth:`parse` (scenario key) or :meth:`from_parameters`.
    """

    mass: float
    inertia: tuple[float, ...]
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def validated(cls, mass: Any, inertia: Any, com: Any = (0.0, 0.0, 0.0),
                  mount_xyz: Any = (0.0, 0.0, 0.0), mount_rpy: Any = (0.0, 0.0, 0.0),
                  names: dict[str, str] | None = None) -> SpacecraftSpec:
        """Check every value; errors name the key or parameter (``names``: field -> name)."""
        nm = names or YAML_NAMES
        m = float(_numbers(mass, (1,), nm['mass'])[0])
        if not 0.0 < m <= MAX_MAGNITUDE:
            raise ModelError(f"{nm['mass']}: must be > 0 and at most {MAX_MAGNITUDE:.0e} kg, "
                             f'got {m:g}')
        mat = inertia_from_values(inertia, nm['inertia'])
        vec = {k: tuple(float(v) for v in _numbers(val, (3,), nm[k]))
               for k, val in (('com', com), ('mount_xyz', mount_xyz), ('mount_rpy', mount_rpy))}
        rpy_name = nm['mount_rpy']
        check_radians(vec['mount_rpy'], rpy_name, DEGREE_ALTERNATIVE.get(
            rpy_name, 'an angle within +-360 deg' if rpy_name.endswith(('_deg', '-deg'))
            else rpy_name + '_deg'))
        return cls(m, tuple(float(v) for v in mat.ravel()), vec['com'], vec['mount_xyz'],
                   vec['mount_rpy'])

    @classmethod
    def parse(cls, spec: Any, field_name: str = 'model.spacecraft') -> SpacecraftSpec:
        """From the scenario key ``model.spacecraft`` (a mapping).

        Keys ``mass``, ``inertia`` (required), ``com``, ``mount_xyz``, ``mount_rpy`` (rad) or
        ``mount_rpy_deg``.
        """
        if isinstance(spec, SpacecraftSpec):
            return spec
        if not isinstance(spec, dict):
            raise ModelError(f'{field_name}: expected a mapping with mass, com, inertia, '
                             'mount_xyz and mount_rpy (or mount_rpy_deg)')
        unknown = sorted(set(spec) - set(YAML_KEYS))
        if unknown:
            raise ModelError(f'{field_name}: unknown keys {unknown}; known: {list(YAML_KEYS)}')
        for key in ('mass', 'inertia'):
            if key not in spec:
                raise ModelError(f'{field_name}.{key}: missing')
        if 'mount_rpy' in spec and 'mount_rpy_deg' in spec:
            raise ModelError(f'{field_name}: give mount_rpy (rad) or mount_rpy_deg, not both')
        names = {k: f'{field_name}.{k}' for k in YAML_NAMES}
        rpy = spec.get('mount_rpy', (0.0, 0.0, 0.0))
        if 'mount_rpy_deg' in spec:
            names['mount_rpy'] = f'{field_name}.mount_rpy_deg'
            rpy = np.radians(_numbers(spec['mount_rpy_deg'], (3,), names['mount_rpy']))
        return cls.validated(spec['mass'], spec['inertia'], spec.get('com', (0.0, 0.0, 0.0)),
                             spec.get('mount_xyz', (0.0, 0.0, 0.0)), rpy, names)

    @classmethod
    def from_parameters(cls, mass: float, com: Any, inertia: Any, mount_xyz: Any,
                        mount_rpy: Any) -> SpacecraftSpec | None:
        """From the node parameters (``spacecraft_*``, ``mount_xyz``, ``mount_rpy``).

        ``spacecraft_mass`` (0 = none), ``spacecraft_com``, ``spacecraft_inertia`` (3 principal
        moments or 9 values), ``mount_xyz``, ``mount_rpy``.  Returns None when no spacecraft
        is given (mass 0 and every other parameter at its default); a mount or inertia
        without a mass is an error.
        """
        n = PARAMETER_NAMES
        if float(_numbers(mass, (1,), n['mass'])[0]) == 0.0:
            given = [n[k] for k, v in (('com', com), ('inertia', inertia),
                                       ('mount_xyz', mount_xyz), ('mount_rpy', mount_rpy))
                     if np.any(np.asarray(list(v), dtype=float) != 0.0)]
            if given:
                raise ModelError(f'{given[0]}: set spacecraft_mass too (0 = no spacecraft: '
                                 'the URDF root link is the base)')
            return None
        if not np.any(np.asarray(list(inertia), dtype=float) != 0.0):
            raise ModelError('spacecraft_inertia: required with spacecraft_mass (3 principal '
                             'moments or 9 values of the inertia about the CoM, kg m^2)')
        return cls.validated(mass, list(inertia), list(com), list(mount_xyz), list(mount_rpy),
                             PARAMETER_NAMES)

    @property
    def inertia_matrix(self) -> np.ndarray:
        """3x3 inertia about the CoM, spacecraft axes [kg m^2]."""
        return np.asarray(self.inertia, dtype=float).reshape(3, 3)

    def mount(self) -> pin.SE3:
        """Pose of the arm's root link frame in the spacecraft frame."""
        return pin.SE3(pin.rpy.rpyToMatrix(*self.mount_rpy), np.asarray(self.mount_xyz))

    def link_inertia(self) -> pin.Inertia:
        """The spacecraft body (about the spacecraft frame origin)."""
        return pin.Inertia(self.mass, np.asarray(self.com), self.inertia_matrix)

    def to_yaml(self) -> dict[str, Any]:
        """The scenario mapping ``model.spacecraft`` (principal moments if diagonal)."""
        mat = self.inertia_matrix
        inertia = (np.diag(mat).tolist() if np.count_nonzero(mat - np.diag(np.diag(mat))) == 0
                   else mat.ravel().tolist())
        return {'mass': self.mass, 'com': list(self.com), 'inertia': inertia,
                'mount_xyz': list(self.mount_xyz), 'mount_rpy': list(self.mount_rpy)}

    def describe(self) -> str:
        """One line for logs and file headers."""
        eig = np.linalg.eigvalsh(self.inertia_matrix)
        return (f'spacecraft {self.mass:.6g} kg, principal inertia '
                f'[{", ".join(f"{v:.6g}" for v in eig)}] kg m^2, CoM {list(self.com)} m; '
                f'mount xyz {list(self.mount_xyz)} m, rpy {list(self.mount_rpy)} rad')


@dataclass
class MountedUrdf:
    """The floating-base URDF and what mounting did."""

    urdf: str                      # URDF text, root link = the spacecraft
    spacecraft_link: str           # its root link
    mount_joint: str               # the fixed joint spacecraft -> arm
    arm_root: str                  # root link of the arm URDF
    replaced: str                  # '' or the massless root link that was replaced ('world')
    arm_mass: float                # every link of the arm URDF [kg] (mount structure included)
    mount_structure_mass: float    # links fixed to the arm's root by fixed joints [kg]
    warnings: list[str] = field(default_factory=list)


def read_robot_file(path: str | Path, source: str = 'model.file') -> str:
    """URDF text of a ``.urdf`` file, or of a ``.xacro`` file expanded with ``xacro``."""
    p = Path(path)
    if not p.is_file():
        raise ModelError(f'{source}: no such file {str(p)!r}')
    if p.suffix != '.xacro':
        return p.read_text(encoding='utf-8')
    try:
        import xacro
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise ModelError(f'{source}: expanding {p.name} needs the xacro package (pip install '
                         'xacro, or apt install ros-jazzy-xacro)') from exc
    try:
        return xacro.process_file(str(p)).toprettyxml(indent='  ')
    except Exception as exc:  # noqa: BLE001 - xacro raises its own XacroException and others
        raise ModelError(f'{source}: xacro could not expand {p.name}: {exc}') from exc


def _parse(text: str, source: str) -> ET.Element:
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    try:
        root = ET.fromstring(text, parser=parser)
    except ET.ParseError as exc:
        raise ModelError(f'{source}: not valid URDF XML: {exc}') from exc
    if root.tag != 'robot':
        raise ModelError(f'{source}: the root element must be <robot>, got <{root.tag}>')
    return root


def _origin(joint: ET.Element, source: str) -> pin.SE3:
    o = joint.find('origin')
    if o is None:
        return pin.SE3.Identity()
    name = f"{source}: joint {joint.get('name')!r} origin"
    xyz = _numbers(o.get('xyz', '0 0 0').split(), (3,), f'{name} xyz')
    rpy = _numbers(o.get('rpy', '0 0 0').split(), (3,), f'{name} rpy')
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def _set_origin(joint: ET.Element, m: pin.SE3) -> None:
    o = joint.find('origin')
    if o is None:
        o = ET.SubElement(joint, 'origin')
    o.set('xyz', ' '.join(f'{v + 0.0:.17g}' for v in m.translation))
    o.set('rpy', ' '.join(f'{v + 0.0:.17g}' for v in pin.rpy.matrixToRpy(m.rotation)))


def _link_mass(link: ET.Element) -> float:
    mass = link.find('inertial/mass')
    return 0.0 if mass is None else float(mass.get('value', 0.0))


def _unique(name: str, taken: set[str]) -> str:
    out, i = name, 1
    while out in taken:
        out, i = f'{name}_{i}', i + 1
    return out


def _structure_mass(links: dict, joints: list, arm_root: str) -> float:
    """Mass of the links rigidly attached to the root (fixed joints only): the mount structure."""
    fixed_children: dict[str, list[str]] = {}
    for j in joints:
        if j.get('type') == 'fixed':
            fixed_children.setdefault(j.find('parent').get('link'), []).append(
                j.find('child').get('link'))
    structure, todo = [arm_root], [arm_root]
    while todo:
        for c in fixed_children.get(todo.pop(), []):
            structure.append(c)
            todo.append(c)
    return sum(_link_mass(links[n]) for n in structure if n in links)


def _spacecraft_link(name: str, spacecraft: SpacecraftSpec) -> ET.Element:
    """The ``<link>`` of the spacecraft body: its mass, CoM and inertia."""
    link = ET.Element('link', name=name)
    inertial = ET.SubElement(link, 'inertial')
    ET.SubElement(inertial, 'origin', xyz=' '.join(f'{v:.17g}' for v in spacecraft.com),
                  rpy='0 0 0')
    ET.SubElement(inertial, 'mass', value=f'{spacecraft.mass:.17g}')
    i = spacecraft.inertia_matrix
    ET.SubElement(inertial, 'inertia', ixx=f'{i[0, 0]:.17g}', ixy=f'{i[0, 1]:.17g}',
                  ixz=f'{i[0, 2]:.17g}', iyy=f'{i[1, 1]:.17g}', iyz=f'{i[1, 2]:.17g}',
                  izz=f'{i[2, 2]:.17g}')
    return link


def mount_urdf(arm_urdf: str, spacecraft: SpacecraftSpec,
               source: str = 'robot_description') -> MountedUrdf:
    """Put the arm of ``arm_urdf`` (URDF text) on ``spacecraft`` (see the module docstring).

    The spacecraft link is named ``spacecraft`` and the mount joint ``spacecraft_mount``
    (suffixed ``_1``, ``_2`` ... should the arm use those names).  Warns when the spacecraft is
    lighter than the arm.
    """
    root = _parse(arm_urdf, source)
    links = {lk.get('name'): lk for lk in root.findall('link')}
    joints = root.findall('joint')
    children = {j.find('child').get('link') for j in joints if j.find('child') is not None}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ModelError(f'{source}: a URDF needs exactly one root link to mount, found '
                         f'{roots}')
    arm_root = roots[0]
    link_name = _unique(SPACECRAFT_LINK, set(links))
    arm_mass = sum(_link_mass(lk) for lk in links.values())

    structure_mass = _structure_mass(links, joints, arm_root)

    root_joints = [j for j in joints if j.find('parent').get('link') == arm_root]
    massless = links[arm_root].find('inertial') is None or _link_mass(links[arm_root]) == 0.0
    mount = spacecraft.mount()
    if massless and len(root_joints) == 1 and root_joints[0].get('type') == 'fixed':
        fixed = root_joints[0]
        child = fixed.find('child').get('link')
        placement = mount * _origin(fixed, source)
        root.remove(links[arm_root])
        root.remove(fixed)
        replaced = arm_root
        joints = [j for j in joints if j is not fixed]
    else:
        child, placement, replaced = arm_root, mount, ''
    joint_name = _unique(MOUNT_JOINT, {j.get('name') for j in joints})

    link = _spacecraft_link(link_name, spacecraft)
    joint = ET.Element('joint', name=joint_name, type='fixed')
    ET.SubElement(joint, 'parent', link=link_name)
    ET.SubElement(joint, 'child', link=child)
    _set_origin(joint, placement)
    note = ET.Comment(
        f' Mounted by ffsm_analysis.model.mounting: {spacecraft.describe()}. Root link '
        f'{arm_root!r}' + (f' (massless, with its fixed joint) replaced by {joint_name!r}'
                           if replaced else f' fixed to {link_name!r} by {joint_name!r}') + ' ')
    for k, element in enumerate((note, link, joint)):
        if element is not note:
            ET.indent(element, space='  ', level=1)
        element.tail = '\n  '
        root.insert(k, element)
    root.text = '\n  '
    warnings = ([] if spacecraft.mass >= arm_mass else [
        f'{source}: the free-floating base (spacecraft, {spacecraft.mass:.6g} kg) is '
        f'lighter than the arm ({arm_mass:.6g} kg, of which {structure_mass:.6g} kg fixed '
        'mount structure): the base will move more than the payload; check the '
        'spacecraft mass'])
    text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding='unicode') + '\n'
    return MountedUrdf(text, link_name, joint_name, arm_root, replaced, arm_mass,
                       structure_mass, warnings)


def light_base_warning(model: pin.Model, source: str, root_link: str = '') -> str | None:
    """A warning when the free-flyer body is lighter than the rest of the arm.

    The free-flyer body is the URDF's root link and what is fixed to it: for an arm URDF that
    is a flange or a pedestal, not a spacecraft.
    """
    base = float(model.inertias[1].mass)
    arm = float(sum(model.inertias[j].mass for j in range(2, model.njoints)))
    if not base < arm:
        return None
    what = f'the root link {root_link!r} and what is fixed to it' if root_link else 'root link'
    return (f'{source}: the free-floating base ({what}: {base:.6g} kg) is lighter than the arm '
            f'({arm:.6g} kg): an arm URDF\'s root is not a spacecraft; mount the arm with '
            'model.spacecraft or the spacecraft_* node parameters (README "Analyze your own '
            'robot")')


def root_link_name(text: str) -> str:
    """Name of the root link of URDF text ('' if there is not exactly one)."""
    root = _parse(text, 'urdf')
    children = {j.find('child').get('link') for j in root.iter('joint')
                if j.find('child') is not None}
    roots = [lk.get('name') for lk in root.iter('link') if lk.get('name') not in children]
    return roots[0] if len(roots) == 1 else ''



# --- the ffsm_mount command ------------------------------------------------------------------
def _flow(values: Any, fmt: str = '.6g') -> str:
    """A YAML flow list; rounding noise below 1e-12 and negative zeros written as 0."""
    return '[' + ', '.join(format((0.0 if abs(float(v)) < 1e-12 else float(v)) + 0.0, fmt)
                           for v in values) + ']'


def _limit_comment(values: np.ndarray, names: list[str]) -> str:
    """A limit list for a YAML comment: finite values, 'none' where the URDF has none."""
    return '[' + ', '.join(format(float(v), '.6g') if math.isfinite(v) else 'none'
                           for v in values) + ']'


def well_conditioned_configuration(um: Any, samples: int = 200, seed: int = 0) -> np.ndarray:
    """A placeholder configuration away from singularities (rad, rounded to 1e-4).

    The largest smallest singular value of J* (Eq. 3) among the mid-range configuration and
    ``samples`` seeded random ones in the middle half of each joint's range ([-pi/2, pi/2] for
    an unbounded joint); deterministic.
    """
    from ffsm_analysis.model.free_floating import FreeFloatingManipulator

    sysm = FreeFloatingManipulator(um.model, unbounded=um.unbounded)
    lo = np.where(um.unbounded, -math.pi, sysm.q_min)
    hi = np.where(um.unbounded, math.pi, sysm.q_max)
    mid, half = 0.5 * (lo + hi), 0.25 * (hi - lo)
    rng = np.random.default_rng(seed)
    best, best_sv = mid, -1.0
    for q in [mid] + list(rng.uniform(mid - half, mid + half, (samples, sysm.n))):
        q = np.round(q, 4)
        sv = np.linalg.svd(sysm.generalized_jacobian(sysm.configuration(q)).j_star,
                           compute_uv=False)
        if sv[-1] > best_sv:
            best, best_sv = q, float(sv[-1])
    return best


def _skeleton_values(mounted: MountedUrdf, urdf_name: str, ee_frame: str) -> dict[str, Any]:
    """What the skeleton of :func:`write_scenario_skeleton` states: limits, home, poses."""
    from ffsm_analysis.model.description import PLACEHOLDER_RATE_EFFORT, load_urdf, normalize_urdf
    from ffsm_analysis.model.free_floating import FreeFloatingManipulator
    from ffsm_analysis.model.poses import euler_zyx

    um = load_urdf(mounted.urdf, ee_frame, urdf_name)
    ee_frame = ee_frame or normalize_urdf(mounted.urdf, urdf_name)[3]
    model = um.model
    names = [model.names[j] for j in range(2, model.njoints)]
    lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    lo = np.where(um.unbounded, -np.inf, lo)
    hi = np.where(um.unbounded, np.inf, hi)
    rate = np.where(model.velocityLimit[6:] >= PLACEHOLDER_RATE_EFFORT, np.inf,
                    model.velocityLimit[6:])
    effort = np.where(model.effortLimit[6:] >= PLACEHOLDER_RATE_EFFORT, np.inf,
                      model.effortLimit[6:])
    effort = np.where(effort > 0.0, effort, np.inf)
    rate = np.where(rate > 0.0, rate, np.inf)
    home = well_conditioned_configuration(um)
    sysm = FreeFloatingManipulator(um.model, unbounded=um.unbounded)
    ee = sysm.ee_pose(sysm.configuration(home))
    pose = np.r_[ee.translation, euler_zyx(ee.rotation)]
    goal = pose + np.r_[0.1, 0.0, 0.0, 0.0, 0.0, 0.0]
    missing = [n for n, r, e in zip(names, rate, effort, strict=True)
               if not (math.isfinite(r) and math.isfinite(e))]
    finite_rate = rate[np.isfinite(rate)]
    finite_effort = effort[np.isfinite(effort)]
    tol_qdot = 0.01 * float(finite_rate.min()) if finite_rate.size else math.radians(0.1)
    tol_tau = 0.01 * float(finite_effort.min()) if finite_effort.size else 1.0
    return dict(names=names, lo=lo, hi=hi, rate=rate, effort=effort, home=home, pose=pose,
                goal=goal, missing=missing, tol_qdot=tol_qdot, tol_tau=tol_tau,
                ee_frame=ee_frame)


def _skeleton_model_and_task(v: dict[str, Any], spacecraft: SpacecraftSpec, urdf_name: str,
                             arm_path: str, scenario_name: str, spacecraft_link: str
                             ) -> list[str]:
    """The skeleton's header, ``model``, ``task`` and ``named_configurations`` lines."""
    names, home, pose, goal, ee_frame = v['names'], v['home'], v['pose'], v['goal'], v['ee_frame']
    sc = spacecraft.to_yaml()
    lines = [
        f'# Scenario skeleton written by ffsm_mount from {arm_path}: the arm mounted on a',
        f'# spacecraft, model {urdf_name} (next to this file). SI units and radians unless a key',
        '# ends in _deg / _deg_s. Fill in the task and the payload (marked TODO).',
        f'scenario: {scenario_name}',
        f'description: {Path(arm_path).name} mounted on a {spacecraft.mass:.6g} kg spacecraft '
        '(ffsm_mount skeleton).',
        'model:',
        f'  file: {urdf_name}      # relative to this file: the floating-base URDF',
        f'  end_effector_frame: {ee_frame}',
        '  base_inertia_scale: 1.0',
        '  # The spacecraft is in that URDF (root link '
        f'{spacecraft_link!r}). The same from the arm URDF itself:',
        f'  #   file: {arm_path}',
        f'  #   spacecraft: {{mass: {sc["mass"]:.6g}, com: {_flow(sc["com"])}, '
        f'inertia: {_flow(sc["inertia"])},',
        f'  #                mount_xyz: {_flow(sc["mount_xyz"])}, mount_rpy: '
        f'{_flow(sc["mount_rpy"], ".17g")}}}',
        'task:',
        '  # TODO: your task. Poses are [x, y, z, phi_1, phi_2, phi_3] in m and rad, in the',
        '  # inertial frame (= the spacecraft frame at t = 0 with base_pose_ini zero), Euler',
        '  # convention R = Rz(phi_1) Ry(phi_2) Rx(phi_3) (intrinsic z-y\'-x\'\', the paper\'s).',
        "  # Placeholder: the end effector at the 'home' configuration, moved 0.1 m along x.",
        f'  ee_pose_ini: {_flow(pose, ".10g")}',
        f'  ee_pose_des: {_flow(goal, ".10g")}',
        '  base_pose_ini: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]',
        '  total_time: 60.0',
        '  accel_time: 15.0',
        '  decel_time: 15.0',
        '  control_period: 0.1',
        '  tracking_mode: 1',
        '  feedback_gain: 0.0',
        '  default_configuration: home',
        'named_configurations:            # rad, joint order ' + ', '.join(names),
        f'  home: {_flow(home, ".10g")}',
        '  # (placeholder: the best-conditioned of 200 configurations in the middle half of the',
        '  # joint ranges, largest sigma_min of J*; replace it with yours)',
    ]
    return lines


def write_scenario_skeleton(mounted: MountedUrdf, spacecraft: SpacecraftSpec, urdf_name: str,
                            arm_path: str, ee_frame: str, scenario_name: str) -> str:
    """The text of a scenario YAML for a mounted arm (model, URDF limits as comments, task).

    The task is a placeholder the user replaces (the end effector at the ``home``
    configuration, :func:`well_conditioned_configuration`, moved 0.1 m along x); it is
    complete, so the file loads and, for an arm of 6 joints or more, runs as is.
    """
    v = _skeleton_values(mounted, urdf_name, ee_frame)
    lines = _skeleton_model_and_task(v, spacecraft, urdf_name, arm_path, scenario_name,
                                     mounted.spacecraft_link)
    names, lo, hi, rate, effort, missing = (v['names'], v['lo'], v['hi'], v['rate'],
                                            v['effort'], v['missing'])
    tol_qdot, tol_tau = v['tol_qdot'], v['tol_tau']
    lines += [
        'payload:',
        '  nominal_mass: 100.0            # TODO: kg (lambda = 1)',
        '  principal_inertia: [10.0, 10.0, 10.0]   # TODO: kg m^2 about the payload CoM',
        f'  com: [0.0, 0.0, 0.0]           # TODO: m, in the frame of joint {names[-1]!r}',
        '  orientation_rpy: [0.0, 0.0, 0.0]',
        '  coefficients: {x: [0.0, 1.0], y: [0.0, 1.0], z: [0.0, 1.0]}',
        'limits:',
        f'  # Joint limits come from {urdf_name} (<limit lower upper velocity effort> of the arm',
        f'  # URDF {Path(arm_path).name}); a key set here overrides them. Per joint',
        f'  # ({", ".join(names)}):',
        f'  #   q_min:    {_limit_comment(lo, names)}   # rad, URDF lower ("none": continuous)',
        f'  #   q_max:    {_limit_comment(hi, names)}   # rad, URDF upper',
        f'  #   qdot_max: {_limit_comment(rate, names)}   # rad/s, URDF velocity',
        f'  #   tau_max:  {_limit_comment(effort, names)}   # N m, URDF effort (tau_min = -)',
    ]
    if missing:
        lines.append(f'  # TODO: {missing} have no rate or effort limit in the URDF (missing or a '
                     'placeholder): set qdot_max / tau_min / tau_max here or in each request')
    lines += [
        '  base_attitude_max_deg: [5.0, 5.0, 5.0]   # spacecraft attitude limit (not in a URDF)',
        '  tol_q_deg: 1.0                 # Eq. 21 tolerances',
        f'  tol_qdot: {tol_qdot:.6g}        # rad/s, 1 % of the smallest rate limit',
        f'  tol_tau: {tol_tau:.6g}         # N m, 1 % of the smallest effort limit',
        '  tol_base_attitude_deg: [0.02, 0.02, 0.02]',
        'search:',
        '  initial_step: 0.02',
        '  max_refinements: 15',
        '  lambda_upper: 1.0',
        'ik:',
        '  tolerance: 1.0e-4',
        '  max_iterations: 100',
        'pso:',
        '  particles: 20',
        '  generations: 10',
        '  seed: 1',
    ]
    return '\n'.join(lines) + '\n'


def _mount_parser() -> Any:
    """The command line of :func:`main` (``ffsm_mount``)."""
    import argparse

    ap = argparse.ArgumentParser(
        prog='ffsm_mount', description='Mount an arm URDF (or xacro) on a free-floating '
        'spacecraft: writes the floating-base URDF and a scenario YAML skeleton.')
    ap.add_argument('arm', help='arm URDF or .xacro file (root link = the mount flange)')
    ap.add_argument('--mass', type=float, required=True, help='spacecraft mass [kg]')
    ap.add_argument('--inertia', type=float, nargs='+', required=True, metavar='I',
                    help='spacecraft inertia about its CoM [kg m^2]: 3 principal moments or '
                    '9 values (row-major), spacecraft axes')
    ap.add_argument('--com', type=float, nargs=3, default=[0.0, 0.0, 0.0], metavar='X',
                    help='spacecraft CoM in its frame [m] (default 0 0 0)')
    ap.add_argument('--mount-xyz', type=float, nargs=3, default=[0.0, 0.0, 0.0], metavar='X',
                    help="position of the arm's root link frame in the spacecraft frame [m]")
    rpy = ap.add_mutually_exclusive_group()
    rpy.add_argument('--mount-rpy', type=float, nargs=3, default=None, metavar='A',
                     help='its roll, pitch, yaw [rad], URDF convention R = Rz Ry Rx')
    rpy.add_argument('--mount-rpy-deg', type=float, nargs=3, default=None, metavar='A',
                     help='the same in degrees')
    ap.add_argument('--ee-frame', default='', help='end-effector frame (default: the tip link '
                    'when the chain has exactly one)')
    ap.add_argument('--name', default='', help='scenario name (default <robot>_mounted)')
    ap.add_argument('-o', '--output', required=True, help='output folder (created)')
    ap.add_argument('--body', nargs='+', default=None, metavar='V',
                    help="the spacecraft body for collision checks (issue #30): 'box X Y Z', "
                    "'cylinder R L', 'capsule R L' or 'sphere R' [m], in the spacecraft frame")
    ap.add_argument('--body-xyz', type=float, nargs=3, default=[0.0, 0.0, 0.0], metavar='X',
                    help='position of the body in the spacecraft frame [m]')
    ap.add_argument('--body-rpy-deg', type=float, nargs=3, default=[0.0, 0.0, 0.0],
                    metavar='A', help='its roll, pitch, yaw [deg]')
    return ap


def body_yaml(body: list[str] | None, xyz: Any, rpy_deg: Any) -> str:
    """The ``geometry.spacecraft`` section of ``--body`` (checked by ``Shape.parse``), or ''."""
    from ffsm_analysis.model.geometry import Shape

    if not body:
        return ''
    try:
        size = [float(v) for v in body[1:]]
    except ValueError as exc:
        raise ModelError(f'--body: sizes must be numbers, got {body[1:]}') from exc
    shape = Shape.parse({body[0]: size if len(size) != 1 else size[0], 'xyz': list(xyz),
                         'rpy_deg': list(rpy_deg)}, '--body')
    d = shape.to_dict()
    return ('\n# The spacecraft body in the spacecraft frame (collision checks, issue #30; '
            'clearance is off\n# until limits.clearance_min is set).\ngeometry:\n'
            f'  spacecraft: {{{shape.kind}: {d[shape.kind]}, xyz: {d["xyz"]}, '
            f'rpy: {d["rpy"]}}}\n')


def main(argv: list[str] | None = None) -> int:
    """``ffsm_mount ARM.urdf|ARM.urdf.xacro --mass M --inertia I.. -o OUT_DIR``.

    Writes ``OUT_DIR/<robot>_mounted.urdf`` (the floating-base URDF) and
    ``OUT_DIR/<robot>_mounted.yaml`` (a scenario skeleton to fill in).
    """
    import hashlib
    import sys

    args = _mount_parser().parse_args(argv)
    names = {'mass': '--mass', 'com': '--com', 'inertia': '--inertia',
             'mount_xyz': '--mount-xyz', 'mount_rpy': '--mount-rpy'}
    mount_rpy = args.mount_rpy or [0.0, 0.0, 0.0]
    if args.mount_rpy_deg is not None:
        names['mount_rpy'], mount_rpy = '--mount-rpy-deg', list(np.radians(args.mount_rpy_deg))
    try:
        spec = SpacecraftSpec.validated(args.mass, args.inertia, args.com, args.mount_xyz,
                                        mount_rpy, names)
        text = read_robot_file(args.arm, 'arm')
        mounted = mount_urdf(text, spec, Path(args.arm).name)
        robot = _parse(text, 'arm').get('name') or Path(args.arm).name.split('.')[0]
        stem = ''.join(c if c.isalnum() or c in '-_' else '_' for c in robot) + '_mounted'
        out = Path(args.output)
        urdf_name = stem + '.urdf'
        header = (f'<!-- Floating-base URDF written by ffsm_mount from {Path(args.arm).name} '
                  f'(md5 {hashlib.md5(text.encode()).hexdigest()}): {spec.describe()}. -->\n')
        urdf = mounted.urdf.replace('<?xml version="1.0"?>\n', '<?xml version="1.0"?>\n'
                                    + header, 1)
        yaml_text = write_scenario_skeleton(mounted, spec, urdf_name,
                                            str(Path(args.arm).resolve()), args.ee_frame,
                                            args.name or stem)
        yaml_text += body_yaml(args.body, args.body_xyz, args.body_rpy_deg)
    except (ValueError, OSError) as exc:
        print(f'ffsm_mount: {exc}', file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    (out / urdf_name).write_text(urdf, encoding='utf-8')
    (out / (stem + '.yaml')).write_text(yaml_text, encoding='utf-8')
    print(f'{out / urdf_name}: {robot} on a {spec.describe()}')
    print(f'  arm {mounted.arm_mass:.6g} kg (mount structure {mounted.mount_structure_mass:.6g}'
          ' kg)' + (f'; massless root link {mounted.replaced!r} and its fixed joint replaced by '
                    f'{mounted.mount_joint!r}' if mounted.replaced else ''))
    print(f'{out / (stem + ".yaml")}: scenario skeleton (fill in the task and the payload)')
    for w in mounted.warnings:
        print(f'warning: {w}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
