"""Maximum load-carrying capacity analysis of free-floating space manipulators."""

import importlib.abc
import sys

__version__ = '0.1.0'

# Flat modules of before the layer layout (commit 9af9c9a, CHANGELOG.md): importing one names
# where it went instead of a bare "No module named".
MOVED = {
    'config': 'scenario.config', 'describe': 'scenario.describe', 'parallel': 'scenario.parallel',
    'problem': 'scenario.problem', 'capacity_breakdown': 'capacity.breakdown',
    'mlcc': 'capacity.mlcc', 'duration': 'capacity.duration', 'reference': 'capacity.reference',
    'time_optimal': 'capacity.time_optimal', 'model_description': 'model.description',
    'free_floating': 'model.free_floating', 'link_tree': 'model.link_tree',
    'mounting': 'model.mounting', 'payload': 'model.payload', 'poses': 'model.poses',
    'scene': 'model.scene', 'attitude_control': 'motion.attitude_control',
    'constraints': 'motion.constraints', 'estimates': 'motion.estimates', 'ik': 'motion.ik',
    'kernel': 'motion.kernel', 'plan_check': 'motion.plan_check',
    'redundancy': 'motion.redundancy', 'tracking': 'motion.tracking',
    'tracking_modes': 'motion.tracking_modes', 'trajectory': 'motion.trajectory',
    'bounds': 'nodes.bounds', 'initial_configuration': 'optimization.initial_configuration',
    'pso': 'optimization.pso', 'trajectory_optimization': 'optimization.trajectory_optimization',
    'atlas': 'study.atlas', 'curves': 'study.curves', 'figures': 'study.figures',
    'intervals': 'study.intervals', 'outputs': 'study.outputs', 'plots': 'study.plots',
    'results_io': 'study.results_io', 'serialization': 'study.serialization',
    'sweeps': 'study.sweeps', 'atlas_cli': 'cli.atlas', 'study_cli': 'cli.study',
}


class _MovedModules(importlib.abc.MetaPathFinder):
    """``import ffsm_analysis.config`` -> ModuleNotFoundError naming ``scenario.config``."""

    def find_spec(self, fullname, path=None, target=None):  # noqa: ANN001, ANN201 - importlib API
        head, _, tail = fullname.partition('.')
        if head == __name__ and tail in MOVED:
            raise ModuleNotFoundError(
                f"No module named '{fullname}': it moved to '{__name__}.{MOVED[tail]}' "
                '(see CHANGELOG.md)', name=fullname)
        return None


if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
    sys.meta_path.append(_MovedModules())
