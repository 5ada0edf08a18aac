"""Setup script of the ffsm_analysis ament_python package."""

from glob import glob
import os

from setuptools import setup

package_name = 'ffsm_analysis'


def files(pattern):
    """Return the files matching pattern, without placeholder files."""
    return [f for f in glob(pattern) if os.path.isfile(f) and not f.endswith('.gitkeep')]


setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name] + [f'{package_name}.{layer}' for layer in (
        'model', 'motion', 'capacity', 'scenario', 'optimization', 'study', 'cli', 'nodes')],
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{package_name}']),
        (f'share/{package_name}', ['package.xml']),
        (f'share/{package_name}/config', files('config/*.yaml')),
        (f'share/{package_name}/config/sros2', files('config/sros2/*.xml')),
        (f'share/{package_name}/launch', files('launch/*.py')),
        (f'share/{package_name}/models', files('models/*')),
        (f'share/{package_name}/rviz', files('rviz/*.rviz')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ffsm maintainers',
    maintainer_email='ffsm@example.com',
    description='Maximum load-carrying capacity analysis of free-floating space manipulators.',
    license='Apache-2.0',
    extras_require={
        'test': ['pytest'],
    },
    entry_points={
        'console_scripts': [
            'analysis_node = ffsm_analysis.nodes.analysis_node:main',
            'planner_node = ffsm_analysis.nodes.planner_node:main',
            'ffsm_demo = ffsm_analysis.demo:main',
            'ffsm_study = ffsm_analysis.cli.study:main',
            'ffsm_atlas = ffsm_analysis.cli.atlas:main',
            'ffsm_mount = ffsm_analysis.model.mounting:main',
        ],
    },
)
