"""The main job end to end: nodes as separate processes, services, table, figures."""

import os
from pathlib import Path
import re
import subprocess
import sys


def test_demo_runs_and_writes_figures(tmp_path):
    out = tmp_path / 'demo'
    proc = subprocess.run(
        [sys.executable, '-m', 'ffsm_analysis.demo', '--output', str(out), '--timeout', '120'],
        capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    text = proc.stdout
    assert 'printed case, A' in text and 'variant: base inertia x100, B' in text
    assert 'planner: /ffsm/joint_trajectory latched with 801 points' in text
    lam = {(m[1], m[2]): float(m[3]) for m in re.finditer(
        r'^(printed case|variant: base inertia x100), ([AB])\s+([0-9.]+)', text, re.M)}
    assert len(lam) == 4
    assert lam[('printed case', 'A')] < 0.005 and lam[('printed case', 'B')] < 0.005
    assert 0.0 < lam[('variant: base inertia x100', 'A')] < 1.0
    assert 0.0 < lam[('variant: base inertia x100', 'B')] < 1.0
    pngs = sorted(Path(out).glob('*.png'))
    assert len(pngs) == 8
    for p in pngs:
        data = p.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 5000
