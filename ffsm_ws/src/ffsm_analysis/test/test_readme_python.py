"""The README's Python example runs as printed and gives the answer its comment quotes.

The variant's configuration B: lambda_max 0.57 with the base attitude binding (the capacity
breakdown's family with the smallest own limit; the demo table and docs/results.md give the same).
"""

import contextlib
import io
from pathlib import Path
import re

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
