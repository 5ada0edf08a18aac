"""Ruff lint check of the ffsm_analysis package."""

import os
import shutil
import subprocess
import sys

import pytest

PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _ruff_command():
    try:
        import ruff  # noqa: F401
    except ImportError:
        exe = shutil.which('ruff')
        return [exe] if exe else None
    return [sys.executable, '-m', 'ruff']


@pytest.mark.linter
def test_ruff():
    cmd = _ruff_command()
    if cmd is None:
        pytest.skip('ruff is not installed (pip install ruff to run the lint check)')
    result = subprocess.run(
        [*cmd, 'check', '--no-cache', '--config', os.path.join(PACKAGE_DIR, 'ruff.toml'),
         PACKAGE_DIR],
        capture_output=True, text=True, check=False)
    assert result.returncode == 0, f'ruff found problems:\n{result.stdout}{result.stderr}'
