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
    from ffsm_analysis.model import load_description

    return load_description(YAML_PATH)


@pytest.fixture(scope='module')
def system(desc):
    """The paper's free-floating manipulator built from the YAML description."""
    from ffsm_analysis.free_floating import FreeFloatingManipulator
    from ffsm_analysis.model import build_model

    return FreeFloatingManipulator(build_model(desc))
