"""Start the analysis and planner nodes on one scenario and one model.

    ros2 launch ffsm_analysis ffsm.launch.py scenario:=variant_base_inertia
    ros2 launch ffsm_analysis ffsm.launch.py robot_description_file:=/path/model.urdf \
        end_effector_frame:=ee_link playback_rate:=10.0 output_root:=/tmp/ffsm record_bag:=bags
    ros2 launch ffsm_analysis ffsm.launch.py robot_description_file:=/path/arm.urdf \
        spacecraft_mass:=2000.0 spacecraft_inertia:="[1500.0, 1800.0, 1600.0]" \
        mount_xyz:="[0.8, 0.0, 0.5]" mount_rpy:="[0.0, 0.0, 0.0]"
    ros2 launch ffsm_analysis ffsm.launch.py scenario:=variant_base_inertia rviz:=true
    ros2 launch ffsm_analysis ffsm.launch.py max_service_seconds:=1200 max_particles:=400

Both nodes always get the same ``scenario``, ``robot_description`` (the URDF text, or the contents
of ``robot_description_file``), ``end_effector_frame`` and spacecraft mount (``spacecraft_*``,
``mount_*``: empty = the node default, no spacecraft); ``playback_rate`` and ``record_bag`` are
the planner's.  ``rviz:=true`` also starts ``rviz2`` (not a dependency of this package:
``ros-jazzy-rviz2``) with the shipped view ``rviz/ffsm.rviz`` (robot model from the planner's
``robot_description``, TF, the analysis markers), its topics remapped to ``namespace``.  The
operator bounds (``max_*`` / ``min_*``, ``nodes/bounds.py``) are launch arguments too, for the
analysis node (empty: its default).
"""

from dataclasses import fields
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
import yaml

from ffsm_analysis.nodes.bounds import RequestBounds
from launch import LaunchDescription

ARGUMENTS = [
    ('scenario', 'paper', 'paper | variant_base_inertia | path to a config file'),
    ('namespace', 'ffsm', 'namespace of both nodes'),
    ('robot_description', '', 'URDF text overriding the scenario model (root link = base)'),
    ('robot_description_file', '', 'path of a URDF file overriding the scenario model'),
    ('end_effector_frame', '', 'end-effector frame of the model (empty: scenario default)'),
    ('playback_rate', '0.0', 'planner playback: 0 off, 1 real time'),
    ('record_bag', '', 'planner: folder (inside output_root) for an MCAP rosbag2 per motion'),
    ('output_root', '', 'the only folder result files and bags go to (empty: ./ffsm_output)'),
    ('dask_scheduler_address', '', 'analysis: Dask scheduler for optimizations and sweeps'),
    ('spacecraft_mass', '', 'mount the URDF arm on a spacecraft of this mass [kg] (empty: none)'),
    ('spacecraft_com', '', 'spacecraft CoM [x, y, z] m in its frame (empty: origin)'),
    ('spacecraft_inertia', '', 'spacecraft inertia about its CoM [kg m^2]: 3 or 9 values'),
    ('mount_xyz', '', "position [m] of the arm's root link in the spacecraft frame"),
    ('mount_rpy', '', "roll, pitch, yaw [rad] of the arm's root link (URDF convention)"),
    ('spacecraft_body_shape', '', "collision body of the spacecraft: box, cylinder, capsule, "
     "sphere (empty: the scenario's geometry.spacecraft)"),
    ('spacecraft_body_size', '', 'its size [m]: box [x, y, z], cylinder/capsule [r, l], sphere r'),
    ('spacecraft_body_xyz', '', 'its position [m] in the spacecraft (base) frame'),
    ('spacecraft_body_rpy', '', 'its roll, pitch, yaw [rad]'),
    ('rviz', 'false', 'true: start rviz2 with the shipped view (rviz/ffsm.rviz)'),
]
# Operator bounds on request effort (nodes/bounds.py RequestBounds, docs/trust.md): one launch
# argument each, empty = the node's default; given to the analysis node.
BOUNDS = tuple(f.name for f in fields(RequestBounds))
ARGUMENTS += [(name, '', f'analysis: operator bound {name} (empty: node default '
                         f'{RequestBounds.__dataclass_fields__[name].default})')
              for name in BOUNDS]
MOUNT = ('spacecraft_mass', 'spacecraft_com', 'spacecraft_inertia', 'mount_xyz', 'mount_rpy')
# Topics of the shipped RViz view (written for the default namespace ffsm).
RVIZ_TOPICS = ('robot_description', 'markers')


def rviz_config() -> str:
    """Path of the installed RViz view."""
    return str(Path(get_package_share_directory('ffsm_analysis')) / 'rviz' / 'ffsm.rviz')


# Ctrl-C: launch sends SIGINT and escalates to SIGTERM after this many seconds.  A node stops
# its jobs within GRACE_S (3 s) and ends itself HARD_DEADLINE_S (7 s) after the signal at the
# latest (ffsm_analysis.nodes.spin); launch's default of 5 s cut that short on a loaded machine.
SIGTERM_TIMEOUT_S = '15'


def _number_list(name, text):
    """A launch argument such as "[1.0e7, 2e7, 3e7]" -> a list of floats (a number -> float)."""
    value = yaml.safe_load(text)
    try:
        if isinstance(value, list):
            return [float(v) for v in value]
        return float(value)
    except (TypeError, ValueError) as exc:
        raise RuntimeError(f'{name}: expected a number or a list of numbers, got '
                           f'{text!r}') from exc


def common_parameters(arg):
    """The parameters both nodes get, from the launch arguments (name -> text)."""
    urdf = arg['robot_description']
    if arg['robot_description_file']:
        if urdf:
            raise RuntimeError('give robot_description or robot_description_file, not both')
        urdf = Path(arg['robot_description_file']).expanduser().read_text()
    common = {'scenario': arg['scenario'], 'robot_description': urdf,
              'end_effector_frame': arg['end_effector_frame']}
    common.update({name: _number_list(name, arg[name]) for name in MOUNT if arg[name].strip()})
    if arg.get('spacecraft_body_shape', '').strip():          # issue #30: the collision body
        common['spacecraft_body_shape'] = arg['spacecraft_body_shape'].strip()
        for name in ('spacecraft_body_size', 'spacecraft_body_xyz', 'spacecraft_body_rpy'):
            if arg.get(name, '').strip():
                value = _number_list(name, arg[name])
                common[name] = value if isinstance(value, list) else [value]
    return common


def bound_parameters(arg):
    """The operator bounds given as launch arguments (name -> int or float)."""
    out = {}
    for name in BOUNDS:
        text = arg.get(name, '').strip()
        if not text:
            continue
        integer = isinstance(RequestBounds.__dataclass_fields__[name].default, int)
        try:
            out[name] = int(text) if integer else float(text)
        except ValueError as exc:
            raise RuntimeError(f'{name}: expected {"an integer" if integer else "a number"}, '
                               f'got {text!r}') from exc
    return out


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    common = common_parameters(arg)
    planner = dict(common, playback_rate=float(arg['playback_rate']),
                   record_bag=arg['record_bag'], output_root=arg['output_root'])
    ns = '/' + arg['namespace'].strip('/') if arg['namespace'].strip('/') else ''
    rviz = Node(package='rviz2', executable='rviz2', name='rviz2', output='screen',
                arguments=['-d', rviz_config()],
                remappings=[(f'/ffsm/{t}', f'{ns}/{t}') for t in RVIZ_TOPICS],
                condition=IfCondition(LaunchConfiguration('rviz')))
    return [
        Node(package='ffsm_analysis', executable='analysis_node', name='analysis',
             namespace=arg['namespace'], parameters=[dict(
                 common, output_root=arg['output_root'],
                 dask_scheduler_address=arg['dask_scheduler_address'],
                 **bound_parameters(arg))], output='screen',
             additional_env={'PYTHONUNBUFFERED': '1'}, sigterm_timeout=SIGTERM_TIMEOUT_S),
        Node(package='ffsm_analysis', executable='planner_node', name='planner',
             namespace=arg['namespace'], parameters=[planner], output='screen',
             additional_env={'PYTHONUNBUFFERED': '1'}, sigterm_timeout=SIGTERM_TIMEOUT_S),
        rviz,
    ]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_nodes)])
