"""The one schema of a scenario YAML file (issue #33): every section, key, unit and default.

:func:`validate` checks a scenario mapping (one file, before ``inherit`` merges it): an unknown or
misspelled key anywhere is a :class:`SchemaError` naming it and the closest valid key
(``task.tracking_mod: unknown key (did you mean 'tracking_mode'?)``).  The values themselves are
checked where they are read (the limits by their family, the model by :mod:`.config`, ...).

The ``limits`` keys come from the constraint registry (every registered family's
:class:`~ffsm_analysis.motion.constraints.LimitField`, with its ``_deg`` / ``_deg_s`` variants),
the ``geometry``, shape and ``model.spacecraft`` keys from the model layer; :func:`markdown`
renders the reference page ``docs/configuration.md`` (``python -m
ffsm_analysis.scenario.schema docs/configuration.md``; ``test_schema.py`` checks it is current).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import difflib
import math
from pathlib import Path
import sys
from typing import Any

from ffsm_analysis.capacity.mlcc import SearchSettings
from ffsm_analysis.model.description import ModelError
from ffsm_analysis.model.geometry import SHAPE_KINDS, GeometrySpec
from ffsm_analysis.model.mounting import YAML_KEYS as SPACECRAFT_KEYS
from ffsm_analysis.motion.constraints import LimitField, registered_families
from ffsm_analysis.motion.ik import IkSettings

__all__ = ['SchemaError', 'Section', 'Key', 'validate', 'scenario_schema', 'markdown']


class SchemaError(ModelError):
    """A scenario key that the schema does not know (or a section of the wrong kind)."""


@dataclass(frozen=True)
class Key:
    """One key: its value kind, unit, default ('' none: required or see the text) and text.

    ``section``: the mapping it holds (fixed keys); ``each``: the mapping each list entry is
    (``one_or_list``: a single such mapping is allowed too).
    """

    name: str
    kind: str
    unit: str = ''
    default: str = ''
    doc: str = ''
    section: Section | None = None
    each: Section | None = None
    one_or_list: bool = False


@dataclass(frozen=True)
class Section:
    """A mapping with fixed keys (``open``: any key, each a ``value`` of the given kind)."""

    name: str
    doc: str
    keys: tuple[Key, ...] = ()
    open: str = ''

    def names(self) -> list[str]:
        """The valid keys, in the schema's order."""
        return [k.name for k in self.keys]


def _shape(name: str, named: bool = False) -> Section:
    kinds = tuple(Key(k, {'sphere': 'number', 'mesh': 'string'}.get(k, 'list'),
                      'file' if k == 'mesh' else 'm', '',
                      {'box': 'full edge lengths x, y, z', 'cylinder': 'radius, length (z)',
                       'capsule': 'radius, length between the hemisphere centres (z)',
                       'sphere': 'radius', 'mesh': 'an STL/OBJ/DAE file or package:// URI'
                       }[k]) for k in SHAPE_KINDS)
    pose = (Key('xyz', 'list', 'm', '[0, 0, 0]', 'position in the owner frame'),
            Key('rpy', 'list', 'rad', '[0, 0, 0]', 'roll, pitch, yaw (R = Rz Ry Rx)'),
            Key('rpy_deg', 'list', 'deg', '', 'rpy in degrees (instead of rpy)'),
            Key('scale', 'list', '', '[1, 1, 1]', 'mesh scale per axis'))
    label = (Key('name', 'string', '', '', 'unique obstacle name'),) if named else ()
    return Section(name, 'A collision shape: exactly one kind, and its pose.',
                   label + kinds + pose)


def _task() -> Section:
    t = [
        Key('ee_pose_ini', 'pose', 'm, rad', '', 'x_e_ini [x, y, z, phi_1, phi_2, phi_3], '
            'R = Rz Ry Rx (default: the first waypoint)'),
        Key('ee_pose_des', 'pose', 'm, rad', '', 'x_e_des (default: the last waypoint)'),
        Key('ee_displacement', 'pose', 'm, rad', '', 'goal relative to the start pose '
            '(exclusive with ee_trajectory)'),
        Key('base_pose_ini', 'pose', 'm, rad', '[0, 0, 0, 0, 0, 0]', 'x_b_ini'),
        Key('total_time', 'number', 's', '80.0', 'duration of the straight-line motion'),
        Key('accel_time', 'number', 's', '20.0', 'trapezoid acceleration phase'),
        Key('decel_time', 'number', 's', '20.0', 'trapezoid deceleration phase'),
        Key('control_period', 'number', 's', '0.1', 'sample time dt'),
        Key('tracking_mode', 'integer', '', '1', 'a registered mode number (1 pose, 2 position '
            '+ fixed base attitude, 3 position + base attitude profile, or register_mode)'),
        Key('feedback_gain', 'number', '1/s', '0.0', '0: open-loop Eq. 10 as in the paper'),
        Key('default_configuration', 'string', '', 'A', 'named configuration of the default '
            'task'),
        Key('ee_trajectory', 'list', '', '', 'waypoints instead of the straight line',
            each=Section('task.ee_trajectory[]', 'One waypoint.', (
                Key('time', 'number', 's', '', 'time of the waypoint'),
                Key('pose', 'pose', 'm, rad', '', '[x, y, z, phi_1, phi_2, phi_3]'),
                Key('velocity', 'list', 'm/s, rad/s', '', 'inertial [v; w] (all points or '
                    'none)')))),
        Key('redundancy_resolution', 'string', '', 'min_norm', 'a registered scheme '
            '(registered_schemes(): min_norm, base_reaction, kinetic_energy, joint_rate, ...)'),
        Key('redundancy_gain', 'number', '', '1.0', 'null-space gain in [0, 1]'),
        Key('base_control', 'string', '', 'free_floating', 'free_floating, reaction_wheels or '
            'cmg (attitude control, docs/wheels.md)'),
        Key('attitude_kp', 'number', '1/s^2', '0.0', 'attitude controller gain'),
        Key('attitude_kd', 'number', '1/s', '0.0', 'attitude controller damping'),
        Key('wheel_torque_saturation', 'list', 'N m', '[]', 'per axis (empty: unsaturated)'),
        Key('wheel_momentum_saturation', 'list', 'N m s', '[]', 'per axis (empty: '
            'unsaturated)'),
    ]
    return Section('task', 'The default task (a request field left empty takes these).',
                   tuple(t))


def _model() -> Section:
    craft = tuple(Key(k, 'list' if k != 'mass' else 'number',
                      {'mass': 'kg', 'com': 'm', 'inertia': 'kg m^2', 'mount_xyz': 'm',
                       'mount_rpy': 'rad', 'mount_rpy_deg': 'deg'}.get(k, ''),
                      {'com': '[0, 0, 0]', 'mount_xyz': '[0, 0, 0]',
                       'mount_rpy': '[0, 0, 0]'}.get(k, ''),
                      {'mass': 'spacecraft mass', 'com': 'its CoM in the base frame',
                       'inertia': '3 principal or 9 entries about the CoM',
                       'mount_xyz': "the arm's root frame in the base frame",
                       'mount_rpy': 'its roll, pitch, yaw',
                       'mount_rpy_deg': 'mount_rpy in degrees'}.get(k, ''))
                  for k in SPACECRAFT_KEYS)
    base = (Key('mass', 'number', 'kg', '', 'free-flyer body mass'),
            Key('com', 'list', 'm', '', 'its CoM in the base frame'),
            Key('inertia', 'list', 'kg m^2', '', '3x3 about the CoM, or ixx/iyy/izz/ixy/iyz/izx'))
    return Section('model', 'The robot model.', (
        Key('file', 'string', 'file', 'paper_7dof.yaml', 'a DH YAML, URDF or xacro file '
            "(relative: the scenario's folder, then models/)"),
        Key('end_effector_frame', 'string', '', '', 'URDF end-effector frame (empty: the tip '
            'link)'),
        Key('base_inertia_scale', 'number', '', '1.0', 'factor on the base rotational inertia'),
        Key('base', 'mapping', '', '', "override of the free-flyer body's mass properties",
            section=Section('model.base', 'Mass properties of the free-flyer body.', base)),
        Key('spacecraft', 'mapping', '', '', 'mount a URDF arm on a spacecraft (mounting.py)',
            section=Section('model.spacecraft', 'The spacecraft the arm is mounted on.',
                            craft))))


def _payload() -> Section:
    axes = tuple(Key(a, 'list', '', '[0, 1]', f'c(lambda) of the {a} axis, ascending powers')
                 for a in 'xyz')
    return Section('payload', 'The payload at lambda = 1 and its c(lambda) (Eq. 14).', (
        Key('frame', 'string', '', '', 'a frame fixed to the last link (empty: the last link)'),
        Key('nominal_mass', 'number', 'kg', '0.0', 'm_load at lambda = 1'),
        Key('principal_inertia', 'list', 'kg m^2', '[0, 0, 0]', 'I_load at lambda = 1'),
        Key('com', 'list', 'm', '[0, 0, 0]', 'p_load in payload.frame'),
        Key('orientation_rpy', 'list', 'rad', '[0, 0, 0]', 'principal axes in payload.frame'),
        Key('coefficients', 'mapping', '', '', 'per principal axis',
            section=Section('payload.coefficients', 'c(lambda) polynomials.', axes)),
        Key('shape', 'mapping', '', '', 'collision shape (clearance)',
            section=_shape('payload.shape'))))


def _limit_keys() -> tuple[Key, ...]:
    out = []
    for cls in registered_families():
        for f in cls.fields:
            out.extend(_limit_field_keys(cls.name, f))
    return tuple(out)


def _limit_field_keys(family: str, f: LimitField) -> list[Key]:
    what = f'{family}: ' + ('Eq. 21 tolerance' if f.name.startswith('tol_') else 'limit')
    kind = {'joints': 'number or list (per joint)', 'xyz': 'number or list (x, y, z)',
            'scalar': 'number', 'axes': 'list (x, y, z) or empty',
            'optional': 'number or empty'}[f.shape]
    deg = f.angle and f.shape != 'optional'
    if f.default is None:
        si_default = deg_default = "the model's"
    elif f.check == 'tolerance' and not f.default:
        si_default = deg_default = f'1 % of {f.of}'
    elif f.shape in ('axes', 'optional') or (f.check == 'off' and not f.default):
        si_default = deg_default = 'off'
    else:
        deg_default = f'{f.default:g}'
        si_default = f'{math.radians(f.default):.6g}' if deg else deg_default
    si = Key(f.name, kind, f.units, si_default, what)
    if not deg:
        return [si]
    # The degree key of a rate ends in _deg_s, of an angle in _deg (the other suffix is refused
    # as a misspelling, although LimitField.from_yaml would read it).
    unit, suffix = ('deg/s', '_deg_s') if '/s' in f.units else ('deg', '_deg')
    return [si, Key(f.name + suffix, kind, unit, deg_default, f'{f.name} in degrees')]


def _geometry() -> Section:
    default = {f.name: f.default for f in fields(GeometrySpec)}
    text = {'spacecraft': ('shape or list', 'm', '', 'the spacecraft body (base frame)'),
            'obstacles': ('list', 'm', '[]', 'named static shapes (inertial frame)'),
            'link_radius': ('number', 'm', 'from mass and length', 'capsule radius of links '
                            'without collision geometry'),
            'package_dirs': ('list', 'folder', '[]', 'mesh search folders'),
            'srdf': ('string', 'file', '', 'an SRDF whose disable_collisions pairs are skipped'),
            'disabled_pairs': ('list', '', '[]', 'more [link_a, link_b] pairs not checked'),
            'missing_mesh': ('string', '', str(default['missing_mesh']), 'error or capsule'),
            'urdf_collision': ('bool', '', str(default['urdf_collision']).lower(),
                               "use the URDF's <collision> elements")}
    keys = []
    for k in GeometrySpec.KEYS:
        kind, unit, dft, doc = text[k]
        shape = {'spacecraft': _shape('geometry.spacecraft'),
                 'obstacles': _shape('geometry.obstacles[]', named=True)}.get(k)
        keys.append(Key(k, kind, unit, dft, doc, each=shape, one_or_list=k == 'spacecraft'))
    return Section('geometry', 'Collision geometry (issue #30; docs/geometry.md).', tuple(keys))


# The pso section belongs to optimization.pso.PsoSettings (a layer above this one): its keys are
# listed here and test_schema.py checks they are PsoSettings' fields.
PSO_KEYS = (
    Key('particles', 'integer', '', '100', 'swarm size'),
    Key('generations', 'integer', '', '100', 'generations'),
    Key('c1', 'number', '', '2.0', 'cognitive coefficient'),
    Key('c2', 'number', '', '2.0', 'social coefficient'),
    Key('inertia_weight', 'number or [start, end]', '', '[0.9, 0.4]', 'chi, or a linearly '
        'decreasing schedule'),
    Key('velocity_clamp', 'number', '', '0.2', 'fraction of the bound range'),
    Key('seed', 'integer', '', '1', 'random seed'),
    Key('update', 'string', '', 'standard', 'standard or paper'),
    Key('boundary', 'string', '', 'clip', 'clip or reflect'),
)


def _dataclass_keys(cls: Any, section: str, units: dict[str, str], text: dict[str, str]
                    ) -> tuple[Key, ...]:
    return tuple(Key(f.name, 'integer' if f.type in ('int', int) else 'number',
                     units.get(f.name, ''), f'{f.default:g}', text[f.name]) for f in fields(cls))


def scenario_schema() -> Section:
    """The schema of a scenario file (built now: the limit keys of every registered family)."""
    return Section('', 'A scenario file.', (
        Key('scenario', 'string', '', 'the file name', 'the scenario name'),
        Key('description', 'string', '', '', 'free text (a result reports it)'),
        Key('inherit', 'string', 'file', '', 'a scenario file this one overrides (relative to '
            'this file)'),
        Key('model', 'mapping', '', '', 'the robot model', section=_model()),
        Key('task', 'mapping', '', '', 'the default task', section=_task()),
        Key('named_configurations', 'mapping', '', '', 'name: q_ini (rad)',
            section=Section('named_configurations', 'Named initial configurations.',
                            open='list (rad)')),
        Key('named_configurations_deg', 'mapping', '', '', 'name: q_ini (deg)',
            section=Section('named_configurations_deg', 'Named initial configurations.',
                            open='list (deg)')),
        Key('payload', 'mapping', '', '', 'the payload', section=_payload()),
        Key('limits', 'mapping', '', '', 'constraint limits and Eq. 21 tolerances',
            section=Section('limits', 'Every registered constraint family\'s limit fields '
                            '(derived from the registry: a family added by register_family '
                            'adds its keys). Without a value: the model\'s joint limits, the '
                            'defaults below.', _limit_keys())),
        Key('search', 'mapping', '', '', 'the line search (Sec. 3.3)',
            section=Section('search', 'The repeated line search.', _dataclass_keys(
                SearchSettings, 'search', {},
                {'initial_step': 'd_lambda', 'max_refinements': 'D_max - 1',
                 'lambda_upper': 'lambda_0, the upper end of the search'}))),
        Key('ik', 'mapping', '', '', 'the IK (Eqs. 22-23)',
            section=Section('ik', 'Newton-Raphson IK.', _dataclass_keys(
                IkSettings, 'ik', {'tolerance': 'rad'},
                {'tolerance': 'xi on |dq|', 'max_iterations': 'N'}))),
        Key('pso', 'mapping', '', '', 'the swarm (Eq. 25)',
            section=Section('pso', 'Particle swarm over the initial configuration.', PSO_KEYS)),
        Key('geometry', 'mapping', '', '', 'collision geometry', section=_geometry()),
    ))


def _unknown(path: str, key: Any, section: Section) -> SchemaError:
    names = section.names()
    close = difflib.get_close_matches(str(key), names, n=1)
    hint = f' (did you mean {close[0]!r}?)' if close else ''
    where = f'{path}.{key}' if path else str(key)
    return SchemaError(f'{where}: unknown key{hint}; known: {names}')


def _check(value: Any, section: Section, path: str) -> None:
    if not isinstance(value, dict):
        raise SchemaError(f'{path or "scenario"}: expected a mapping, got '
                          f'{type(value).__name__}')
    if section.open:
        return
    by_name = {k.name: k for k in section.keys}
    for name, v in value.items():
        key = by_name.get(name)
        if key is None:
            raise _unknown(path, name, section)
        here = f'{path}.{name}' if path else str(name)
        if key.section is not None and v is not None:
            _check(v, key.section, here)
        elif key.each is not None and v is not None:
            items = [v] if key.one_or_list and isinstance(v, dict) else v
            if not isinstance(items, list):
                raise SchemaError(f'{here}: expected a list, got {type(v).__name__}')
            for i, item in enumerate(items):
                _check(item, key.each, here if isinstance(v, dict) else f'{here}[{i}]')


def validate(cfg: Any, source: str = '') -> None:
    """Check the keys of one scenario mapping against :func:`scenario_schema` (SchemaError).

    ``source``: the file, added to the message.
    """
    try:
        _check(cfg, scenario_schema(), '')
    except SchemaError as exc:
        if not source:
            raise
        raise SchemaError(f'{exc} (in {source})') from None


# --- the reference page ------------------------------------------------------------------------
INTRO = """# Configuration

A scenario file (`ffsm_ws/src/ffsm_analysis/config/*.yaml`) holds the model file, the default task
(x_e_ini, x_e_des, timing, tracking mode), named configurations (`named_configurations_deg`), the
payload (m_load, I_load, p_load in `payload.frame`, c(λ) polynomials), the limits and Eq. 21
tolerances (degree keys end in `_deg` / `_deg_s`; everything else SI), the search and the IK/PSO
settings. A scenario may `inherit` another. Every key is checked: an unknown or misspelled key
anywhere is an error naming it and the closest valid key
(`task.tracking_mod: unknown key (did you mean 'tracking_mode'?)`).

This page is generated from the schema (`ffsm_analysis/scenario/schema.py`):
`python -m ffsm_analysis.scenario.schema docs/configuration.md` (`test_schema.py` checks it is
current). The `limits` keys are those of the registered constraint families.

Node parameters: `scenario` (name or path), `robot_description` (URDF text whose
root link is the base; overrides the model), `publish_motion_in_result` (analysis),
`playback_rate` (planner: 0 off, 1 real time), `tf_hold_period` (planner: s between /tf
repeats of the held pose; 0 off), `frame_id`, `end_effector_frame` (both nodes;
empty = the scenario's) and `record_bag` (planner: a folder inside `output_root`; each
published motion is written there as an MCAP rosbag2 `motion_NNN` with the `rosbags` library:
joint states, base poses, trajectories, markers, model). Parameters are read once, at start-up,
and are read-only afterwards (`ros2 param set` answers `Trying to set a read-only parameter`),
except those the nodes read at run time: `playback_rate` (validated: [0, 1000]) and
`publish_motion_in_result`.

Robot models: a DH YAML description (`models/paper_7dof.yaml`) or a URDF. The shipped URDF is
generated from the YAML and tested to give the same M, J and τ:

```bash
python -m ffsm_analysis.model.description models/paper_7dof.yaml models/paper_7dof.urdf
```
"""


def _cell(text: str) -> str:
    return text.replace('|', '\\|') if text else ''


def _table(section: Section, title: str, out: list[str], nested: list[tuple[str, Section]]
           ) -> None:
    out += ['', f'## `{title}`' if title else '## Top-level sections', '', section.doc, '']
    if section.open:
        out += [f'Any name; each value: {section.open}.']
        return
    out += ['| key | value | unit | default | meaning |', '|---|---|---|---|---|']
    for k in section.keys:
        sub = k.section or k.each
        if sub is not None:
            nested.append((sub.name, sub))
        doc = k.doc + (f' (see `{sub.name}`)' if sub is not None else '')
        out.append(f'| `{k.name}` | {_cell(k.kind)} | {_cell(k.unit)} | {_cell(k.default)} | '
                   f'{_cell(doc)} |')


def markdown() -> str:
    """The page ``docs/configuration.md``: the intro and one table per section."""
    out = [INTRO.rstrip('\n')]
    queue: list[tuple[str, Section]] = [('', scenario_schema())]
    seen: set[str] = set()
    while queue:
        title, section = queue.pop(0)
        if title in seen:
            continue
        seen.add(title)
        _table(section, title, out, queue)
    return '\n'.join(out) + '\n'


def main(argv: list[str] | None = None) -> int:
    """Write :func:`markdown` to the file given (or print it)."""
    args = sys.argv[1:] if argv is None else argv
    if args:
        Path(args[0]).write_text(markdown(), encoding='utf-8')
    else:
        print(markdown(), end='')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
