"""One exception base (issue #33): every project exception is an FfsmError with field/reason."""

import importlib
import inspect
import pickle
import pkgutil

import pytest

import ffsm_analysis
from ffsm_analysis.model.errors import CATEGORIES, Canceled, FfsmError, InputError, category_of

# Modules of the ROS layer need rclpy and the messages; the core ones do not.
ROS_MODULES = ('ffsm_analysis.nodes', 'ffsm_analysis.demo')


def _project_exceptions(with_ros: bool) -> dict[str, type]:
    found = {}
    for info in pkgutil.walk_packages(ffsm_analysis.__path__, 'ffsm_analysis.'):
        if info.name.startswith(ROS_MODULES) and not with_ros:
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if (inspect.isclass(obj) and issubclass(obj, BaseException)
                    and obj.__module__ == info.name):
                found[f'{info.name}.{name}'] = obj
    return found


def test_every_core_exception_derives_from_ffsm_error():
    found = _project_exceptions(with_ros=False)
    assert len(found) >= 15                    # the core's classes were found at all
    assert not [k for k, c in found.items() if not issubclass(c, FfsmError)]


def test_every_node_exception_derives_from_ffsm_error():
    pytest.importorskip('rclpy')
    pytest.importorskip('ffsm_msgs')
    found = _project_exceptions(with_ros=True)
    nodes = {k: c for k, c in found.items() if k.startswith('ffsm_analysis.nodes')}
    assert {'ffsm_analysis.nodes.conversions.RequestError',
            'ffsm_analysis.nodes.conversions.IkFailed'} <= set(nodes)
    assert not [k for k, c in found.items() if not issubclass(c, FfsmError)]


def test_builtin_bases_are_kept_for_existing_callers():
    from ffsm_analysis.model.description import ModelError
    from ffsm_analysis.motion.kernel import KernelUnavailable
    from ffsm_analysis.motion.tracking import RunCanceled
    from ffsm_analysis.motion.trajectory import TaskError
    from ffsm_analysis.scenario.parallel import EvaluationCanceled, WorkersLost

    assert issubclass(ModelError, ValueError) and issubclass(TaskError, ValueError)
    assert issubclass(KernelUnavailable, RuntimeError) and issubclass(WorkersLost, RuntimeError)
    # the two "canceled" classes share one meaning
    assert issubclass(RunCanceled, Canceled) and issubclass(EvaluationCanceled, Canceled)
    assert category_of(RunCanceled('x')) == category_of(EvaluationCanceled()) == 'canceled'


def test_field_and_reason_come_from_the_message_or_keywords():
    from ffsm_analysis.motion.trajectory import TaskError

    e = TaskError('task.tracking_mode: unknown mode 9 (one of [1, 2, 3])')
    assert (e.field, e.reason) == ('task.tracking_mode', 'unknown mode 9 (one of [1, 2, 3])')
    k = InputError(field='limits.q_min', reason='must be finite')
    assert str(k) == 'limits.q_min: must be finite' and k.field == 'limits.q_min'
    plain = FfsmError('something broke')
    assert (plain.field, plain.reason) == ('', 'something broke')
    back = pickle.loads(pickle.dumps(e))      # worker processes send them back
    assert type(back) is TaskError and back.field == 'task.tracking_mode'


def test_categories_cover_builtins():
    assert category_of(KeyError('x')) == 'invalid'
    assert category_of(ValueError('x')) == 'invalid'
    assert category_of(RuntimeError('x')) == 'internal'
    assert {c.category for c in (FfsmError, InputError, Canceled)} <= set(CATEGORIES)


def test_nodes_map_every_category_to_one_error_code():
    pytest.importorskip('rclpy')
    msgs = pytest.importorskip('ffsm_msgs.msg')
    from ffsm_analysis.nodes import analysis_node as an
    from ffsm_analysis.nodes.conversions import IkFailed, RequestError
    from ffsm_analysis.scenario.parallel import EvaluationCanceled

    r = msgs.MlccResult
    assert set(an.ERROR_CODES) == set(CATEGORIES)
    assert an.error_kind(RequestError('task.dt: bad')) == r.INVALID_REQUEST
    assert an.error_kind(IkFailed('no')) == r.IK_FAILED
    assert an.error_kind(EvaluationCanceled()) == r.CANCELED
    assert an.error_kind(KeyError('x')) == r.INVALID_REQUEST
    assert an.error_kind(ZeroDivisionError()) == r.INTERNAL_ERROR
