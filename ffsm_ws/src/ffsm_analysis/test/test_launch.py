"""Launch tests of ffsm.launch.py: ``launch_test`` (launch_testing) runs launch_tests/*.py.

The ``launch_test`` runner is used rather than launch_testing's pytest plugin, whose hooks do
not work with pytest 9 (pytest.ini).  Needs launch_testing (``make test`` installs it from
../shared/ros2cli); skipped with the reason otherwise.
"""

from pathlib import Path
import shutil
import subprocess

from conftest import separate_domain_env
import pytest

LAUNCH_TEST = shutil.which('launch_test')
HERE = Path(__file__).resolve().parent


@pytest.mark.skipif(LAUNCH_TEST is None, reason='no launch_test (launch_testing): '
                    '../shared/ros2cli is absent (make test installs it from there) and no ROS '
                    'install is sourced')
@pytest.mark.parametrize('name', ['launch_ffsm.py'])
def test_launch_file(name, tmp_path):
    xml = tmp_path / 'launch_test.xml'
    p = subprocess.run([LAUNCH_TEST, str(HERE / 'launch_tests' / name), f'--junit-xml={xml}'],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path,
                       env=separate_domain_env(2))
    out = p.stdout + p.stderr
    print(out[-6000:])
    assert p.returncode == 0, out[-6000:]
    assert 'test_arguments_and_outputs' in xml.read_text()
    assert 'test_exit_codes' in xml.read_text()
