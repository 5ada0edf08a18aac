"""The README's Python example runs as printed and gives the answer its comment quotes.

The variant's configuration B: lambda_max 0.57 with the base attitude binding (the capacity
breakdown's family with the smallest own limit; the demo table and docs/results.md give the same).

The example passes the scenario's search settings (issue #35, F10: without them a scenario
asking for capacity up to lambda_upper 10 was capped at 1): run again on a scenario whose
search stops at lambda_upper 0.3, it must print at most 0.3.
"""

import contextlib
import dataclasses
import io
from pathlib import Path
import re

from ffsm_analysis.scenario import config

README = Path(__file__).resolve().parents[4] / 'README.md'


def test_readme_python_block_runs_and_prints_what_it_says():
    blocks = re.findall(r'```python\n(.*?)```', README.read_text(), re.S)
    assert len(blocks) == 1, 'the README has one Python example'
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], 'README.md', 'exec'), {})          # noqa: S102 - our own README
    lam, kind = out.getvalue().split()
    expected = re.search(r'# ([0-9.]+) (\w+)\n', blocks[0])
    assert abs(float(lam) - float(expected.group(1))) < 1e-9
    assert kind == expected.group(2) == 'base_attitude'


def test_readme_python_block_uses_the_scenarios_search(monkeypatch):
    block = re.findall(r'```python\n(.*?)```', README.read_text(), re.S)[0]
    real = config.load_scenario

    def capped(name):
        sc = real(name)
        return dataclasses.replace(sc, search=dataclasses.replace(sc.search, lambda_upper=0.3))

    monkeypatch.setattr(config, 'load_scenario', capped)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, 'README.md', 'exec'), {})               # noqa: S102 - our own README
    lam, kind = out.getvalue().split()
    assert float(lam) <= 0.3 + 1e-12 and kind != ''
