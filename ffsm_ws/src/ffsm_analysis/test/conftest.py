"""Test isolation: the in-process ROS graph of the tests gets its own DDS domain."""

import os
from pathlib import Path
import random

import pytest

# A leftover node of a demo or another checkout on the same machine must not answer the tests'
# service calls: pick a domain (1..101 keeps DDS ports out of the ephemeral range) unless the
# caller fixed one for the test run.
os.environ.setdefault('FFSM_TEST_DOMAIN_ID', str(random.randint(20, 101)))
os.environ['ROS_DOMAIN_ID'] = os.environ['FFSM_TEST_DOMAIN_ID']


def _perturb_named_configurations() -> None:
    """``FFSM_TEST_PERTURB=eps``: every named configuration is ``q * (1 + eps)`` (issue #19).

    The rounding-level robustness check (``test_numeric_robustness.py``) runs the golden and
    cross-path tests so: a test whose expected values hold only for the exact bits of its input
    (one machine's rounding) fails there.
    """
    eps = float(os.environ.get('FFSM_TEST_PERTURB', '0') or 0.0)
    if eps == 0.0:
        return
    from ffsm_analysis.scenario import config

    named = config.Scenario.configuration

    def configuration(self, name):
        return named(self, name) * (1.0 + eps)

    config.Scenario.configuration = configuration


_perturb_named_configurations()


def separate_domain_env(offset: int = 1) -> dict[str, str]:
    """Environment for tests that launch node processes: a DDS domain of their own.

    The in-process graphs of the other test modules live in this session's domain; a launched
    graph next to them would see their (possibly lingering) servers under the same names.
    """
    own = int(os.environ['ROS_DOMAIN_ID'])
    domain = 20 + (own - 20 + 41 * offset) % 82          # stays in 20..101, never == own
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')


@pytest.fixture(scope='module')
def python_loop():
    """Run a module's tracking on the Python loop (``FFSM_KERNEL=python``).

    For comparisons that are about the Python formulation to the last bit: golden values written
    by the Python loop, or exact scheme-vs-min_norm equalities (the non-min_norm schemes always
    run in Python).  The compiled kernel (issue #13) agrees with it to rounding, and on the
    paper's near-singular full runs (sigma_min of J* ~ 1e-2) rounding grows to O(1) as it does
    for any second formulation; kernel vs Python loop is ``test_kernel.py``.
    """
    old = os.environ.get('FFSM_KERNEL')
    os.environ['FFSM_KERNEL'] = 'python'
    yield
    if old is None:
        os.environ.pop('FFSM_KERNEL', None)
    else:
        os.environ['FFSM_KERNEL'] = old


YAML_PATH = Path(__file__).resolve().parents[1] / 'models' / 'paper_7dof.yaml'


@pytest.fixture(scope='module')
def desc():
    """The paper's DH description (models/paper_7dof.yaml)."""
    from ffsm_analysis.model.description import load_description

    return load_description(YAML_PATH)


@pytest.fixture(scope='module')
def system(desc):
    """The paper's free-floating manipulator built from the YAML description."""
    from ffsm_analysis.model.description import build_model
    from ffsm_analysis.model.free_floating import FreeFloatingManipulator

    return FreeFloatingManipulator(build_model(desc))


# --- test tiers (issue #19): `make test` runs all, `make test-fast` only the core -------------
# A module's tier by what it starts; core is the default (no marker).  Single tests inside a
# module may add their own marker (e.g. the subprocess tests of test_node_security.py).
TIERS = {
    'ros': {'test_nodes', 'test_node_tasks', 'test_node_security', 'test_fuzz', 'test_any_robot',
            'test_node_capacity', 'test_node_hardening', 'test_mounting_nodes',
            'test_node_describe', 'test_new_arm_end_to_end', 'test_node_trajectory',
            'test_node_atlas', 'test_node_wheels', 'test_node_pricing', 'test_node_trust',
            'test_node_geometry'},
    'system': {'test_demo', 'test_launch', 'test_readme_cli', 'test_mounting_cli',
               'test_atlas_cluster', 'test_docs'},       # test_docs: mkdocs builds (~12 s)
    'slow': {'test_redundancy_study', 'test_numeric_robustness', 'test_canadarm2_card',
             'test_forensics', 'test_time_optimal'},
}
SLOW_TESTS = {                   # single core tests of several seconds (the fast lane skips them)
    'test_mlcc_matches_reference_search',
    'test_optimized_path_beats_the_straight_line_and_reproduces_its_lambda',
    'test_same_seed_same_result_and_pso_too',
    'test_wheel_families_bind_the_held_capacity',      # issue #22: four capacity searches
    'test_the_optimized_path_keeps_its_clearance_checked_with_coal',   # issue #30: two CMA-ES
}
SYSTEM_TESTS = {                 # tests of core modules that start processes of their own
    'test_workers_die_with_a_killed_parent', 'test_busy_node_stops_on_signal_and_its_workers_die',
    'test_signal_ends_a_process_whose_spin_never_returns', 'test_script_runs_standalone',
    'test_a_frozen_or_killed_worker_is_replaced_and_its_items_redone',
    'test_a_stopped_worker_dies_with_its_parent',
    'test_a_second_node_of_the_same_name_refuses_to_start',
    # worker process pools and dask clusters
    'test_process_executor_cancels_within_one_evaluation', 'test_dask_identical_to_serial',
    'test_sweep_serial_equals_process_pool', 'test_process_pool_identical_to_serial',
    'test_worker_processes_build_the_mounted_model', 'test_process_pool_gives_the_serial_result',
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rsplit('.', 1)[-1]
        for tier, modules in TIERS.items():
            if module in modules:
                item.add_marker(getattr(pytest.mark, tier))
        if item.originalname in SYSTEM_TESTS:
            item.add_marker(pytest.mark.system)
        if item.originalname in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
