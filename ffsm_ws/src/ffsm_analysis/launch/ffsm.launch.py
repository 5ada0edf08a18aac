"""Start the analysis and planner nodes with a shipped scenario (ROS 2 installs with launch)."""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description():
    scenario = LaunchConfiguration('scenario')
    namespace = LaunchConfiguration('namespace')
    playback = LaunchConfiguration('playback_rate')
    urdf = LaunchConfiguration('robot_description')
    params = {'scenario': scenario, 'robot_description': urdf}
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='paper',
                              description='paper | variant_base_inertia | path to a config file'),
        DeclareLaunchArgument('namespace', default_value='ffsm'),
        DeclareLaunchArgument('playback_rate', default_value='0.0',
                              description='planner playback: 0 off, 1 real time'),
        DeclareLaunchArgument('robot_description', default_value='',
                              description='URDF text overriding the scenario model'),
        Node(package='ffsm_analysis', executable='analysis_node', name='analysis',
             namespace=namespace, parameters=[params], output='screen'),
        Node(package='ffsm_analysis', executable='planner_node', name='planner',
             namespace=namespace, output='screen',
             parameters=[dict(params, playback_rate=playback)]),
    ])
