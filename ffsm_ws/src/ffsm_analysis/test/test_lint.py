"""Ruff lint check of the ffsm_analysis package."""

import collections
import os
import re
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


MYPY_BASELINE = os.path.join(PACKAGE_DIR, 'test', 'mypy_baseline.txt')
_MYPY_ERROR = re.compile(r'^(ffsm_analysis/\S+\.py):\d+: error:')


def _mypy_counts(output: str) -> collections.Counter:
    return collections.Counter(m.group(1) for line in output.splitlines()
                               if (m := _MYPY_ERROR.match(line)))


def _baseline() -> dict[str, int]:
    with open(MYPY_BASELINE, encoding='utf-8') as f:
        rows = [line.split() for line in f if line.strip() and not line.startswith('#')]
    return {path: int(n) for path, n in rows}


def test_mypy_error_counts_are_parsed():
    out = ('ffsm_analysis/a.py:3: error: x  [attr-defined]\n'
           'ffsm_analysis/a.py:9: note: see\nffsm_analysis/b/c.py:1: error: y  [misc]\n'
           'ffsm_analysis/a.py:4: error: z  [index]\nFound 3 errors in 2 files\n')
    assert _mypy_counts(out) == {'ffsm_analysis/a.py': 2, 'ffsm_analysis/b/c.py': 1}
    base = _baseline()
    assert base and all(os.path.isfile(os.path.join(PACKAGE_DIR, p)) for p in base)


@pytest.mark.linter
@pytest.mark.slow            # ~40-90 s on 2 cores: not in the fast lane
def test_mypy():
    """mypy over the package (mypy.ini): no module has more errors than its baseline."""
    try:
        import mypy  # noqa: F401
    except ImportError:
        pytest.skip('mypy is not installed (pip install -r ffsm_ws/requirements.txt)')
    path = PACKAGE_DIR + os.pathsep + os.environ.get('PYTHONPATH', '')
    result = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', os.path.join(PACKAGE_DIR, 'mypy.ini'),
         '-p', 'ffsm_analysis'], cwd=PACKAGE_DIR, capture_output=True, text=True, check=False,
        env=dict(os.environ, PYTHONPATH=path))
    assert result.returncode in (0, 1), f'mypy did not run:\n{result.stdout}{result.stderr}'
    counts, base = _mypy_counts(result.stdout), _baseline()
    grown = {p: (n, base.get(p, 0)) for p, n in counts.items() if n > base.get(p, 0)}
    assert not grown, ('new mypy errors (module: found, allowed); fix them:\n'
                       + '\n'.join(line for line in result.stdout.splitlines()
                                   if any(line.startswith(p + ':') for p in grown))
                       + f'\n{grown}')
