"""JSON and CSV writers of analysis results (NaN as null, angles in rad)."""

from __future__ import annotations

from collections.abc import Mapping
import csv
import dataclasses
import enum
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .figures import plot_attainable, plot_constraint_curves

if TYPE_CHECKING:
    from .curves import ConstraintCurves
    from .sweeps import SweepResult

import numpy as np
import pinocchio as pin

from .poses import vector_from_pose


# --- output ----------------------------------------------------------------------------------
def jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy -> lists/floats, NaN/inf -> None, tuples -> lists.

    Dataclasses become objects keyed by field name, or by ``metadata['json_key']`` where a
    field sets one (e.g. ``lambdas`` -> ``'lambda'``, which is no Python identifier).
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return str(obj)
    if isinstance(obj, pin.SE3):
        return jsonable(vector_from_pose(obj))
    if isinstance(obj, enum.Enum):
        return obj.name.lower()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.metadata.get('json_key', f.name): jsonable(getattr(obj, f.name))
                for f in dataclasses.fields(obj)}
    return obj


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
