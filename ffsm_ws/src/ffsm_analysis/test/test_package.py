"""Package-level smoke tests of ffsm_analysis."""

import ast
import os
import xml.etree.ElementTree as ET

PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _setup_keyword(name):
    """Return the literal value of a keyword argument of setup() in setup.py."""
    with open(os.path.join(PACKAGE_DIR, 'setup.py')) as f:
        tree = ast.parse(f.read())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'setup':
            for kw in node.keywords:
                if kw.arg == name:
                    return ast.literal_eval(kw.value)
    raise AssertionError(f'setup() has no {name!r} keyword')


def test_package_xml_parses_and_matches_setup():
    root = ET.parse(os.path.join(PACKAGE_DIR, 'package.xml')).getroot()
    assert root.tag == 'package'
    assert root.get('format') == '3'
    assert root.findtext('name') == 'ffsm_analysis'
    assert root.findtext('export/build_type') == 'ament_python'
    assert root.findtext('version') == _setup_keyword('version')


def test_version_matches_module():
    import ffsm_analysis

    assert ffsm_analysis.__version__ == _setup_keyword('version')


def test_entry_points_declared():
    scripts = _setup_keyword('entry_points')['console_scripts']
    names = {s.split('=')[0].strip(): s.split('=')[1].strip() for s in scripts}
    assert set(names) == {'analysis_node', 'planner_node', 'ffsm_demo', 'ffsm_study', 'ffsm_mount',
                          'ffsm_atlas'}
    for target in names.values():
        module, _, func = target.partition(':')
        assert module.startswith('ffsm_analysis.') and func == 'main'


def test_ffsm_msgs_in_ament_index():
    from ament_index_python.packages import get_package_share_directory

    share = get_package_share_directory('ffsm_msgs')
    assert os.path.isfile(os.path.join(share, 'package.xml'))
    assert os.path.isdir(os.path.join(share, 'msg'))


def test_launch_waits_longer_than_the_nodes_hard_deadline():
    """Ctrl-C of ros2 launch: SIGTERM only after the node's own hard deadline has ended it.

    The launch default (5 s) escalated before a node on a loaded machine had finished its
    graceful stop (GRACE_S) or its deadline (HARD_DEADLINE_S), so it died by SIGTERM (rc -15).
    """
    from ffsm_analysis.nodes import GRACE_S, HARD_DEADLINE_S

    with open(os.path.join(PACKAGE_DIR, 'launch', 'ffsm.launch.py')) as f:
        tree = ast.parse(f.read())
    value = next(ast.literal_eval(n.value) for n in ast.walk(tree)
                 if isinstance(n, ast.Assign) and getattr(n.targets[0], 'id', '')
                 == 'SIGTERM_TIMEOUT_S')
    assert float(value) >= HARD_DEADLINE_S + 2 * GRACE_S
    text = open(os.path.join(PACKAGE_DIR, 'launch', 'ffsm.launch.py')).read()
    assert text.count('sigterm_timeout=SIGTERM_TIMEOUT_S') == 2       # both nodes
