"""JSON and CSV writers of analysis results (NaN as null, angles in rad)."""

from __future__ import annotations

from collections.abc import Mapping
import csv
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ffsm_analysis.study.serialization import jsonable

if TYPE_CHECKING:
    from ffsm_analysis.study.curves import ConstraintCurves
    from ffsm_analysis.study.sweeps import SweepResult

__all__ = ['jsonable', 'write_curves_csv', 'write_json', 'write_sweep_outputs']


# --- output ----------------------------------------------------------------------------------
def write_json(obj: Any, path: str | Path) -> Path:
    """Write ``jsonable(obj)`` (strict JSON) to ``path``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(jsonable(obj), indent=1, allow_nan=False), encoding='utf-8')
    return p


def write_curves_csv(curves: Mapping[str, ConstraintCurves], path: str | Path) -> Path:
    """One row per (configuration, lambda); angles in degrees."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(['configuration', 'lambda', 'phi_b_max_deg', 'tau_max_Nm',
                    'qdot_max_deg_s', 'joint_angle_margin_deg', 'feasible', 'status',
                    'violation'])
        for label, c in curves.items():
            for i, lam in enumerate(c.lambdas):
                w.writerow([label, f'{lam:.6g}', f'{math.degrees(c.phi_b_max[i]):.6g}',
                            f'{c.tau_max[i]:.6g}', f'{math.degrees(c.qdot_max[i]):.6g}',
                            f'{math.degrees(c.joint_angle_margin[i]):.6g}',
                            int(bool(c.feasible[i])), c.status[i], c.violation[i]])
    return p


def write_sweep_outputs(r: SweepResult, out: str | Path) -> list[Path]:
    """JSON, CSV curves and figures (Figs. 10-11 and the attainable lambda_max) of a sweep."""
    from ffsm_analysis.study.figures import (  # matplotlib: only when used
        plot_attainable,
        plot_constraint_curves,
    )

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [write_json(r.to_dict(), out / 'sweep.json')]
    if r.configurations:
        curves = {f'#{c.index}': c.curves for c in r.configurations if c.curves is not None}
        files.append(write_curves_csv(curves, out / 'sweep_curves.csv'))
        plot_constraint_curves(curves, out, 'sweep', shade='union', allowable=r.allowable)
        comp = [c.lambda_max for c in r.configurations if c.competent]
        files.append(plot_attainable(comp, r.attainable, r.allowable,
                                     out / 'sweep_attainable.png'))
    return files
