"""Plain JSON types from results (numpy, NaN, enums, poses, dataclasses): one function.

Kept apart from the writers (:mod:`ffsm_analysis.study.results_io`) so that result types can
serialize
themselves without importing the writers (which import them: no import circle).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
from typing import Any

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.poses import vector_from_pose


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
