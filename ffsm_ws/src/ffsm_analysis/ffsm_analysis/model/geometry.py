"""Collision geometry beside the kinematic model: shapes, scene, signed distances (issue #30).

A :class:`CollisionScene` holds a ``pin.GeometryModel`` built for a
:class:`~ffsm_analysis.model.free_floating.FreeFloatingManipulator` and the *active pairs* whose
signed distance (coal, negative when the shapes overlap) the ``clearance`` constraint family bounds
from below along the free-floating motion.  Its objects:

* the arm's links: the URDF's ``<collision>`` elements (box, cylinder, sphere, capsule, mesh;
  meshes resolved through ``package://``/``file://`` and the search folders of
  :class:`GeometrySpec`), or, for links without collision geometry (a DH model, a URDF without
  ``<collision>``), capsules along the chain from the joint's origin to the next joint's origin
  (to the end-effector frame on the last link), radius from :attr:`GeometrySpec.link_radius` or
  :func:`default_link_radius`;
* the spacecraft body (a shape in the base frame, moving with the free-flying base);
* the payload's shape (in the payload frame: its CoM and principal axes in the last link), which
  stays while lambda scales the payload's mass and inertia;
* static obstacles in the inertial frame (a station module, the target).

Pairs: every two objects on different bodies, except adjacent bodies (parent and child in the
joint tree, through bodies without geometry, e.g. the zero-length link between two wrist joints),
the payload with the last link and the links adjacent to it (the grasp), two static obstacles, and
the pairs an SRDF's ``<disable_collisions>`` or :attr:`GeometrySpec.disabled_pairs` names (the
MoveIt convention).  The pair groups are ``arm-self``, ``arm-spacecraft``, ``payload-arm``,
``payload-spacecraft``, ``arm-obstacle``, ``payload-obstacle`` and ``spacecraft-obstacle``.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from heapq import heappop, heappush
import math
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pinocchio as pin

from ffsm_analysis.model.description import ModelError

SHAPE_KINDS = ('box', 'cylinder', 'sphere', 'capsule', 'mesh')
MISSING_MESH = ('error', 'capsule')
MAX_OBSTACLES = 64               # static obstacles in one scene
MAX_MESH_BYTES = 64 * 2**20      # a mesh file larger than this is refused
LINK_DENSITY = 1000.0            # kg/m^3: effective density of a hollow link (default radius)
MIN_LINK_RADIUS = 0.02           # m
MAX_RADIUS_FRACTION = 0.25       # default radius <= this fraction of the link's length
# Counters of the clearance checks (benchmarks read them): distance queries and samples covered.
STATS = {'queries': 0, 'samples': 0}
GROUPS = ('arm-self', 'arm-spacecraft', 'payload-arm', 'payload-spacecraft', 'arm-obstacle',
          'payload-obstacle', 'spacecraft-obstacle')


class GeometryError(ModelError):
    """Invalid collision geometry (a shape, a mesh that cannot be found, ...); names the field."""


def _numbers(value: Any, n: int, field_name: str, positive: bool = False) -> tuple[float, ...]:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    except (TypeError, ValueError) as exc:
        raise GeometryError(f'{field_name}: expected {n} numbers, got {value!r}') from exc
    if arr.size != n or not np.all(np.isfinite(arr)):
        raise GeometryError(f'{field_name}: expected {n} finite numbers, got {arr.tolist()}')
    if positive and np.any(arr <= 0.0):
        raise GeometryError(f'{field_name}: must be > 0, got {arr.tolist()}')
    return tuple(float(x) for x in arr)


def _pose_of(spec: dict, field_name: str) -> tuple[float, ...]:
    """``xyz`` (m) and ``rpy`` (rad) or ``rpy_deg`` of a mapping: 6 numbers."""
    xyz = _numbers(spec.get('xyz', (0.0, 0.0, 0.0)), 3, f'{field_name}.xyz')
    if 'rpy' in spec and 'rpy_deg' in spec:
        raise GeometryError(f'{field_name}: give rpy (rad) or rpy_deg, not both')
    if 'rpy_deg' in spec:
        rpy = tuple(math.radians(x) for x in _numbers(spec['rpy_deg'], 3,
                                                      f'{field_name}.rpy_deg'))
    else:
        rpy = _numbers(spec.get('rpy', (0.0, 0.0, 0.0)), 3, f'{field_name}.rpy')
    if any(abs(a) > 2.0 * math.pi for a in rpy):
        raise GeometryError(f'{field_name}.rpy: angles must lie in [-2 pi, 2 pi] rad (degrees: '
                            f'rpy_deg), got {list(rpy)}')
    return xyz + rpy


def se3_of(pose: Sequence[float]) -> pin.SE3:
    """SE3 of ``[x, y, z, roll, pitch, yaw]`` (m, rad; R = Rz Ry Rx)."""
    return pin.SE3(pin.rpy.rpyToMatrix(*pose[3:6]), np.asarray(pose[:3], dtype=float))


@dataclass(frozen=True)
class Shape:
    """A collision shape in its owner's frame (SI units).

    ``kind``: ``box`` (``size`` = full edge lengths x, y, z), ``cylinder`` and ``capsule``
    (radius, length of the axis along z; a capsule's length is between its hemisphere centres),
    ``sphere`` (radius) or ``mesh`` (``mesh``: the file, ``scale`` per axis).  ``pose``:
    ``[x, y, z, roll, pitch, yaw]`` of the shape in the owner's frame.
    """

    kind: str
    size: tuple[float, ...] = ()
    pose: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    mesh: str = ''
    scale: tuple[float, ...] = (1.0, 1.0, 1.0)

    @classmethod
    def parse(cls, spec: Any, field_name: str, base_dir: Path | None = None,
              package_dirs: Sequence[str] = ()) -> Shape:
        """A shape from YAML/JSON: exactly one kind, and its pose.

        ``{box: [x, y, z]}``, ``{cylinder: [r, l]}``, ``{capsule: [r, l]}``, ``{sphere: r}`` or
        ``{mesh: file, scale: [...]}``, plus ``xyz`` and ``rpy`` (rad) or ``rpy_deg``.
        """
        if isinstance(spec, Shape):
            return spec
        if not isinstance(spec, dict):
            raise GeometryError(f'{field_name}: expected a mapping with one of {SHAPE_KINDS}, '
                                f'got {type(spec).__name__}')
        kinds = [k for k in SHAPE_KINDS if k in spec]
        unknown = sorted(set(spec) - set(SHAPE_KINDS) - {'xyz', 'rpy', 'rpy_deg', 'scale',
                                                          'name'})
        if unknown:
            raise GeometryError(f'{field_name}.{unknown[0]}: unknown key; known: '
                                f"{list(SHAPE_KINDS) + ['xyz', 'rpy', 'rpy_deg', 'scale']}")
        if len(kinds) != 1:
            raise GeometryError(f'{field_name}: give exactly one of {SHAPE_KINDS}, got {kinds}')
        kind = kinds[0]
        pose = _pose_of(spec, field_name)
        if kind == 'mesh':
            path = resolve_mesh(str(spec['mesh']), base_dir, package_dirs, f'{field_name}.mesh')
            scale = _numbers(spec.get('scale', (1.0, 1.0, 1.0)), 3, f'{field_name}.scale',
                             positive=True)
            return cls('mesh', (), pose, str(path), scale)
        n = {'box': 3, 'cylinder': 2, 'capsule': 2, 'sphere': 1}[kind]
        size = _numbers(spec[kind], n, f'{field_name}.{kind}', positive=True)
        return cls(kind, size, pose)

    def placement(self) -> pin.SE3:
        """The shape's pose in its owner's frame."""
        return se3_of(self.pose)

    def geometry(self) -> coal.CollisionGeometry:
        """The coal geometry (a mesh as its BVH)."""
        if self.kind == 'box':
            return coal.Box(*self.size)
        if self.kind == 'cylinder':
            return coal.Cylinder(self.size[0], self.size[1])
        if self.kind == 'capsule':
            return coal.Capsule(self.size[0], self.size[1])
        if self.kind == 'sphere':
            return coal.Sphere(self.size[0])
        return coal.MeshLoader().load(self.mesh, np.asarray(self.scale, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (YAML/JSON): the form :meth:`parse` reads."""
        out: dict[str, Any] = {'xyz': list(self.pose[:3]), 'rpy': list(self.pose[3:])}
        if self.kind == 'mesh':
            out.update(mesh=self.mesh, scale=list(self.scale))
        else:
            out[self.kind] = list(self.size) if len(self.size) > 1 else self.size[0]
        return out

    def describe(self) -> str:
        """One line: kind and size."""
        if self.kind == 'mesh':
            return f'mesh {Path(self.mesh).name}'
        return f"{self.kind} {' x '.join(f'{s:.4g}' for s in self.size)} m"


def resolve_mesh(uri: str, base_dir: Path | None, package_dirs: Sequence[str],
                 field_name: str) -> Path:
    """The file of a mesh URI: ``package://pkg/rel``, ``file:///abs`` or a (relative) path.

    ``package://pkg/rel`` is looked up as ``DIR/pkg/rel`` and ``DIR/rel`` in every search folder;
    a ``file://`` path that does not exist (another machine's absolute path) by its file name in
    the search folders.  Only regular files, at most :data:`MAX_MESH_BYTES`.
    """
    parsed = urlparse(uri)
    dirs = [Path(d) for d in package_dirs] + ([base_dir] if base_dir is not None else [])
    if parsed.scheme == 'package':
        rel = unquote(parsed.path).lstrip('/')
        candidates = [d / parsed.netloc / rel for d in dirs] + [d / rel for d in dirs]
    elif parsed.scheme == 'file':
        p = Path(unquote(parsed.path))
        candidates = [p] + [d / p.name for d in dirs]
    elif parsed.scheme in ('', ):
        p = Path(uri)
        candidates = [p] if p.is_absolute() else [d / p for d in dirs]
    else:
        raise GeometryError(f'{field_name}: unsupported URI scheme {parsed.scheme!r} in {uri!r} '
                            "(package://, file:// or a path)")
    for c in candidates:
        if c.is_file():
            if c.stat().st_size > MAX_MESH_BYTES:
                raise GeometryError(f'{field_name}: mesh {str(c)!r} is larger than '
                                    f'{MAX_MESH_BYTES // 2**20} MiB')
            return c.resolve()
    raise GeometryError(f'{field_name}: mesh {uri!r} not found (searched '
                        f'{[str(d) for d in dirs] or "no folder"}; give geometry.package_dirs, or '
                        "geometry.missing_mesh: capsule to use the link's capsule instead)")


def default_link_radius(mass: float, length: float) -> float:
    """Capsule radius of a link of ``mass`` (kg) and ``length`` (m) without collision geometry.

    A cylinder of the effective density of a hollow link (:data:`LINK_DENSITY`), clamped to
    [:data:`MIN_LINK_RADIUS`, :data:`MAX_RADIUS_FRACTION` x length].
    """
    if length <= 0.0:
        return MIN_LINK_RADIUS
    r = math.sqrt(max(mass, 0.0) / (LINK_DENSITY * math.pi * length))
    return float(min(max(r, MIN_LINK_RADIUS), max(MAX_RADIUS_FRACTION * length,
                                                  MIN_LINK_RADIUS)))


@dataclass(frozen=True)
class GeometrySpec:
    """What the collision scene is built from, beyond the model itself (scenario ``geometry:``).

    ``spacecraft``: the spacecraft body in the base frame (one shape, or a list: a bus and its
    arrays, ...); ``obstacles``: named static shapes in
    the inertial frame; ``link_radius``: capsule radius of links without collision geometry
    (None: :func:`default_link_radius`); ``package_dirs``: mesh search folders; ``srdf``: a file
    whose ``<disable_collisions link1= link2=>`` pairs are not checked; ``disabled_pairs``: more
    such pairs by link name; ``missing_mesh``: ``error`` (default) or ``capsule`` (the link's
    capsule, with a warning); ``urdf_collision``: use the URDF's ``<collision>`` elements.
    """

    spacecraft: tuple[Shape, ...] = ()
    obstacles: tuple[tuple[str, Shape], ...] = ()
    link_radius: float | None = None
    package_dirs: tuple[str, ...] = ()
    srdf: str = ''
    disabled_pairs: tuple[tuple[str, str], ...] = ()
    missing_mesh: str = 'error'
    urdf_collision: bool = True

    KEYS = ('spacecraft', 'obstacles', 'link_radius', 'package_dirs', 'srdf', 'disabled_pairs',
            'missing_mesh', 'urdf_collision')

    @classmethod
    def parse(cls, section: Any, base_dir: Path | None = None,
              field_name: str = 'geometry') -> GeometrySpec:
        """From a scenario's ``geometry`` mapping (None or empty: the defaults)."""
        if section is None:
            return cls()
        if isinstance(section, GeometrySpec):
            return section
        if not isinstance(section, dict):
            raise GeometryError(f'{field_name}: expected a mapping')
        unknown = sorted(set(section) - set(cls.KEYS))
        if unknown:
            raise GeometryError(f'{field_name}.{unknown[0]}: unknown key; known: {list(cls.KEYS)}')
        dirs = tuple(str(d) for d in (section.get('package_dirs') or ()))
        if base_dir is not None:
            dirs = tuple(str(d if Path(d).is_absolute() else base_dir / d) for d in dirs)
        body = section.get('spacecraft')
        obstacles = section.get('obstacles') or []
        if not isinstance(obstacles, list) or len(obstacles) > MAX_OBSTACLES:
            raise GeometryError(f'{field_name}.obstacles: expected a list of at most '
                                f'{MAX_OBSTACLES} shapes')
        obs = []
        for i, o in enumerate(obstacles):
            name = str((o or {}).get('name', f'obstacle_{i}')) if isinstance(o, dict) else ''
            obs.append((name, Shape.parse(o, f'{field_name}.obstacles[{i}]', base_dir, dirs)))
        if len({n for n, _ in obs}) != len(obs):
            raise GeometryError(f'{field_name}.obstacles: names must be unique')
        radius = section.get('link_radius')
        if radius is not None:
            radius = _numbers(radius, 1, f'{field_name}.link_radius', positive=True)[0]
        pairs = []
        for i, p in enumerate(section.get('disabled_pairs') or []):
            if not isinstance(p, list | tuple) or len(p) != 2:
                raise GeometryError(f'{field_name}.disabled_pairs[{i}]: expected [link, link]')
            pairs.append((str(p[0]), str(p[1])))
        missing = str(section.get('missing_mesh', 'error'))
        if missing not in MISSING_MESH:
            raise GeometryError(f'{field_name}.missing_mesh: one of {MISSING_MESH}, got '
                                f'{missing!r}')
        srdf = str(section.get('srdf', '') or '')
        if srdf and base_dir is not None and not Path(srdf).is_absolute():
            srdf = str(base_dir / srdf)
        bodies = body if isinstance(body, list) else [] if body is None else [body]
        if len(bodies) > MAX_OBSTACLES:
            raise GeometryError(f'{field_name}.spacecraft: at most {MAX_OBSTACLES} shapes')
        parts = tuple(Shape.parse(b, f'{field_name}.spacecraft' + (f'[{i}]' if len(bodies) > 1
                                                                     else ''), base_dir, dirs)
                      for i, b in enumerate(bodies))
        return cls(parts, tuple(obs), radius, dirs, srdf, tuple(pairs), missing,
                   bool(section.get('urdf_collision', True)))

    def with_spacecraft(self, body: Shape | None) -> GeometrySpec:
        """A copy with another spacecraft body (node parameters, ``ffsm_mount``)."""
        return replace(self, spacecraft=(body,) if body is not None else ())


@dataclass(frozen=True)
class SceneObject:
    """One collision object: its name, the body it belongs to, its joint and pose in it."""

    name: str
    body: str                 # the link (for pairs and SRDF); 'spacecraft', 'payload', obstacle
    joint: int                # 0: inertial frame (obstacle), 1: the base, >= 2: an arm joint
    placement: tuple[float, ...]   # 12 numbers: rotation (row-major) and translation
    shape: Shape
    role: str                 # 'arm', 'spacecraft', 'payload' or 'obstacle'

    def se3(self) -> pin.SE3:
        """The object's pose in its joint's frame."""
        p = np.asarray(self.placement, dtype=float)
        return pin.SE3(p[:9].reshape(3, 3), p[9:])


def _flat(m: pin.SE3) -> tuple[float, ...]:
    return tuple(float(x) for x in np.r_[m.rotation.ravel(), m.translation])


@dataclass
class SceneData:
    """The mutable part of distance queries: a ``pin.GeometryData`` (one per thread/run)."""

    geometry: pin.GeometryData


class CollisionScene:
    """The collision objects of one system (and payload shape) and their active pairs.

    Build with :func:`build_scene`; :meth:`with_payload` adds a payload's shape.  Distances need a
    ``pin.Data`` of the system's model (any copy: the run's workspace) and a :class:`SceneData`
    (:meth:`create_data`).  Picklable (rebuilt from its objects).
    """

    def __init__(self, objects: Sequence[SceneObject], pairs: Sequence[tuple[int, int]],
                 notes: Sequence[str] = (), warnings: Sequence[str] = (),
                 adjacency: dict[str, frozenset[str]] | None = None,
                 disabled: frozenset[frozenset[str]] = frozenset(),
                 last_joint: int = -1) -> None:
        self.objects = tuple(objects)
        self.pairs = tuple((int(a), int(b)) for a, b in pairs)
        self.notes = list(notes)
        self.warnings = list(warnings)
        self.adjacency = adjacency or {}
        self.disabled = disabled
        self.last_joint = last_joint
        gm = pin.GeometryModel()
        for o in self.objects:
            gm.addGeometryObject(pin.GeometryObject(o.name, o.joint, o.se3(), o.shape.geometry()))
        for a, b in self.pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.model = gm
        self.pair_names = [f'{self.objects[a].name} | {self.objects[b].name}'
                           for a, b in self.pairs]
        self.pair_groups = [_group(self.objects[a].role, self.objects[b].role)
                            for a, b in self.pairs]
        self._with: dict[tuple, CollisionScene] = {}
        self._reach: dict[int, tuple[pin.Model, Any]] = {}

    def __reduce__(self) -> tuple:
        return CollisionScene, (self.objects, self.pairs, self.notes, self.warnings,
                                self.adjacency, self.disabled, self.last_joint)

    @property
    def size(self) -> int:
        """Number of active pairs P (the clearance quantity's columns)."""
        return len(self.pairs)

    def create_data(self) -> SceneData:
        """A fresh :class:`SceneData` (distance requests: signed distances)."""
        return SceneData(pin.GeometryData(self.model))

    def with_payload(self, shape: Shape | None, placement: pin.SE3) -> CollisionScene:
        """This scene plus the payload's ``shape`` at ``placement`` in the last link (cached)."""
        if shape is None or self.last_joint < 2:
            return self
        key = (shape, _flat(placement))
        got = self._with.get(key)
        if got is None:
            obj = SceneObject('payload', 'payload', self.last_joint,
                              _flat(placement * shape.placement()), shape, 'payload')
            got = _scene(list(self.objects) + [obj], self.adjacency, self.disabled,
                         self.last_joint, self.notes, self.warnings)
            if len(self._with) > 16:
                self._with.clear()
            self._with[key] = got
        return got

    # --- distances ---------------------------------------------------------------------------
    def distances(self, model: pin.Model, data: pin.Data, sd: SceneData,
                  q: np.ndarray) -> np.ndarray:
        """(P,) signed distance of every active pair at configuration ``q`` (m; < 0: overlap)."""
        if not self.pairs:
            return np.zeros(0)
        return self.series(model, data, sd, np.asarray(q, dtype=float)[None])[0]

    def series(self, model: pin.Model, data: pin.Data, sd: SceneData,
               qfull: np.ndarray) -> np.ndarray:
        """(k, P) signed distances along the configurations ``qfull`` (k, nq).

        Pair by pair (``computeDistance``): reading back all of ``distanceResults`` from Python
        costs several times the distance queries themselves.
        """
        out = np.zeros((qfull.shape[0], self.size))
        gm, gd = self.model, sd.geometry
        fk, place, dist = pin.forwardKinematics, pin.updateGeometryPlacements, pin.computeDistance
        pairs = range(self.size)
        for i, q in enumerate(qfull):
            fk(model, data, q)
            place(model, data, gm, gd)
            out[i] = [dist(gm, gd, p).min_distance for p in pairs]
        return out

    def pair_series(self, model: pin.Model, data: pin.Data, sd: SceneData, qfull: np.ndarray,
                    pair: int) -> np.ndarray:
        """(k,) signed distance of one pair along ``qfull``."""
        gm, gd = self.model, sd.geometry
        out = np.zeros(qfull.shape[0])
        for i, q in enumerate(qfull):
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, gm, gd)
            out[i] = pin.computeDistance(gm, gd, pair).min_distance
        return out

    def first_below(self, model: pin.Model, data: pin.Data, sd: SceneData, qfull: np.ndarray,
                    limit: float, stop: int) -> tuple[int, int, float] | None:
        """The first sample j < ``stop`` with a pair closer than ``limit``: (j, pair, distance).

        The pair is the closest one at that sample.  Exact, with fewer distance queries than
        samples: a pair's distance depends only on the relative pose of its two objects, so it
        changes between samples by at most the bound of :meth:`pair_bounds` (the steps of the
        joints between the two objects times their reach; the base's motion only for a pair
        with a static obstacle).  After a query with margin ``m`` above ``limit`` the pair is
        not queried again while its accumulated bound stays below ``m``: it cannot be closer
        than ``limit`` there.  Each sample that some pair needs costs one forward kinematics
        and one ``computeDistance`` per pair due.
        """
        if not self.pairs or stop <= 0:
            return None
        bounds = self.pair_bounds(model, qfull[:stop])
        if bounds is None:
            return self._first_below_every_sample(model, data, sd, qfull, limit, stop)
        gm, gd = self.model, sd.geometry
        fk, place, dist = pin.forwardKinematics, pin.updateGeometryPlacements, pin.computeDistance
        cum = bounds.T.tolist()
        due = [(0, p) for p in range(self.size)]      # a heap of (next sample, pair)
        queries, found = 0, None
        while due and due[0][0] < stop:
            j = due[0][0]
            fk(model, data, qfull[j])
            place(model, data, gm, gd)
            queries += 1
            while due and due[0][0] == j:
                _, p = heappop(due)
                d = dist(gm, gd, p).min_distance
                if d < limit:
                    found = j
                    break
                c = cum[p]
                heappush(due, (max(j + 1, bisect_right(c, c[j] + (d - limit) * (1.0 - 1e-9)
                                                       - 1e-12)), p))
            if found is not None:
                break
        STATS['samples'] += stop
        STATS['queries'] += queries
        if found is None:
            return None
        d_all = [dist(gm, gd, p).min_distance for p in range(self.size)]
        k = int(np.argmin(d_all))
        return found, k, float(d_all[k])

    def _first_below_every_sample(self, model: pin.Model, data: pin.Data, sd: SceneData,
                                  qfull: np.ndarray, limit: float,
                                  stop: int) -> tuple[int, int, float] | None:
        """:meth:`first_below` without a motion bound: every sample, all pairs at once."""
        gm, gd = self.model, sd.geometry
        results = gd.distanceResults
        for j in range(stop):
            k = pin.computeDistances(model, data, gm, gd, qfull[j])
            d = results[k].min_distance
            if d < limit:
                STATS['samples'] += stop
                STATS['queries'] += j + 1
                return j, int(k), float(d)
        STATS['samples'] += stop
        STATS['queries'] += stop
        return None

    def pair_bounds(self, model: pin.Model, qfull: np.ndarray) -> np.ndarray | None:
        """(k, P) accumulated bound of how much each pair's distance can change from sample 0.

        Per step ``sum_j |dq_j| R_j(p)`` over the joints between the pair's two objects (from
        their common ancestor: the joints above it move both rigidly), ``R_j(p)`` the farthest a
        point of the object beyond joint j is from its axis (1 for a prismatic joint); plus
        ``|dp_b| + theta R_b`` for a pair with a static obstacle (the base moves the other).
        None when a joint is neither revolute nor prismatic (no bound: every sample).
        """
        coef = self._coefficients(model)
        if coef is None or qfull.shape[0] == 0:
            return None
        w_arm, w_trans, w_rot = coef
        dq = np.abs(np.diff(qfull[:, 7:], axis=0))
        steps = dq @ w_arm
        if np.any(w_trans):
            dp = np.linalg.norm(np.diff(qfull[:, :3], axis=0), axis=1)
            qa, qb = qfull[:-1, 3:7], qfull[1:, 3:7]
            sign = np.where(np.einsum('ij,ij->i', qa, qb) < 0.0, -1.0, 1.0)
            chord = np.linalg.norm(qb - sign[:, None] * qa, axis=1)
            theta = 4.0 * np.arcsin(np.clip(0.5 * chord, 0.0, 1.0))
            steps = steps + dp[:, None] * w_trans + theta[:, None] * w_rot
        return np.vstack((np.zeros((1, self.size)), np.cumsum(steps, axis=0)))

    def _coefficients(self, model: pin.Model
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        key = id(model)
        got = self._reach.get(key)
        if got is None or got[0] is not model:
            got = (model, _pair_coefficients(model, self.objects, self.pairs))
            self._reach = {key: got}
        return got[1]

    def closest(self, model: pin.Model, data: pin.Data, sd: SceneData,
                q: np.ndarray) -> tuple[float, str]:
        """The smallest distance at ``q`` and its pair's name (inf, '' without pairs)."""
        d = self.distances(model, data, sd, q)
        if d.size == 0:
            return math.inf, ''
        k = int(np.argmin(d))
        return float(d[k]), self.pair_names[k]


    def world_placements(self, model: pin.Model, data: pin.Data,
                         q: np.ndarray) -> list[tuple[SceneObject, pin.SE3]]:
        """Every object with its pose in the inertial frame at configuration ``q`` (markers)."""
        pin.forwardKinematics(model, data, q)
        return [(o, (data.oMi[o.joint] if o.joint > 0 else pin.SE3.Identity()) * o.se3())
                for o in self.objects]

    def describe(self) -> list[str]:
        """One line per object: name, body, role and shape."""
        return [f'{o.name}: {o.role} on {o.body}, {o.shape.describe()}' for o in self.objects]


def _extent(o: SceneObject) -> float:
    """The farthest a point of ``o`` is from its joint's origin (m; bounding sphere)."""
    geom = o.shape.geometry()
    geom.computeLocalAABB()
    m = o.se3()
    return float(np.linalg.norm(m.translation + m.rotation @ np.asarray(geom.aabb_center))
                 + geom.aabb_radius)


def _path_reach(model: pin.Model, o: SceneObject) -> dict[int, float]:
    """Joint -> the farthest a point of ``o`` is from that joint's origin (bound).

    For the joints from ``o``'s own up to the root: the chain's lengths plus its extent.
    """
    out, dist, j = {}, _extent(o), o.joint
    while j >= 1:
        out[j] = dist
        dist += float(np.linalg.norm(model.jointPlacements[j].translation))
        j = model.parents[j]
    return out


def _pair_coefficients(model: pin.Model, objects: Sequence[SceneObject],
                       pairs: Sequence[tuple[int, int]]
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Per pair: joint (n, P), base translation (P,) and rotation (P,) factors of the bound.

    Those of :meth:`CollisionScene.pair_bounds`; None for a joint that is neither revolute nor
    prismatic.
    """
    if model.nq != model.nv + 1:         # continuous joints (cos, sin): no per-joint steps
        return None
    kinds = {}
    for j in range(2, model.njoints):
        name = model.joints[j].shortname()
        if model.joints[j].nv != 1 or not name.startswith(('JointModelR', 'JointModelP')):
            return None
        kinds[j] = 'P' if name.startswith('JointModelP') else 'R'
    reach = [_path_reach(model, o) for o in objects]
    n = model.nv - 6
    w_arm, w_trans, w_rot = np.zeros((n, len(pairs))), np.zeros(len(pairs)), np.zeros(len(pairs))
    for p, (a, b) in enumerate(pairs):
        ra, rb = reach[a], reach[b]
        common = set(ra) & set(rb)               # the joints that move both objects rigidly
        for r in (ra, rb):
            for j, dist in r.items():
                if j in common or j < 2:
                    continue
                iv = model.joints[j].idx_v - 6
                w_arm[iv, p] += 1.0 if kinds[j] == 'P' else dist
        if objects[a].joint == 0 or objects[b].joint == 0:   # a static obstacle: the base moves
            moving = rb if objects[a].joint == 0 else ra
            w_trans[p], w_rot[p] = 1.0, moving.get(1, 0.0)
    return w_arm, w_trans, w_rot


def _group(a: str, b: str) -> str:
    roles = {a, b}
    if roles == {'arm'}:
        return 'arm-self'
    if 'payload' in roles:
        other = (roles - {'payload'}) or {'arm'}
        return f'payload-{next(iter(other))}'
    if 'obstacle' in roles:
        other = (roles - {'obstacle'}) or {'arm'}
        return ('spacecraft-obstacle' if 'spacecraft' in other else 'arm-obstacle')
    return 'arm-spacecraft'


def _active(a: SceneObject, b: SceneObject, adjacency: dict[str, frozenset[str]],
            disabled: frozenset[frozenset[str]], last_body: str) -> bool:
    if a.joint == b.joint or a.body == b.body:
        return False
    if a.joint == 0 and b.joint == 0:
        return False
    if frozenset((a.body, b.body)) in disabled:
        return False
    if b.body in adjacency.get(a.body, frozenset()):
        return False
    if 'payload' in (a.body, b.body):
        other = b if a.body == 'payload' else a
        if other.body == last_body or other.body in adjacency.get(last_body, frozenset()):
            return False        # the grasp: the payload touches the last link and its neighbours
    return True


def _scene(objects: list[SceneObject], adjacency: dict[str, frozenset[str]],
           disabled: frozenset[frozenset[str]], last_joint: int, notes: Sequence[str],
           warnings: Sequence[str]) -> CollisionScene:
    last_body = next((o.body for o in objects if o.joint == last_joint and o.role == 'arm'), '')
    pairs = [(i, j) for i in range(len(objects)) for j in range(i + 1, len(objects))
             if _active(objects[i], objects[j], adjacency, disabled, last_body)]
    return CollisionScene(objects, pairs, notes, warnings, adjacency, disabled, last_joint)


# --- building -------------------------------------------------------------------------------


@dataclass
class _Build:
    system: Any
    spec: GeometrySpec
    base_dir: Path | None
    objects: list[SceneObject] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    capsule_links: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)      # meshes replaced by capsules

    @property
    def model(self) -> pin.Model:
        return self.system.model

    def body_of(self, joint: int) -> str:
        if joint == 1:
            return self.system.body_name(1)
        return self.system.body_name(joint)

    def add(self, name: str, body: str, joint: int, placement: pin.SE3, shape: Shape,
            role: str) -> None:
        taken = {o.name for o in self.objects}
        unique, k = name, 1
        while unique in taken:
            unique, k = f'{name}_{k}', k + 1
        self.objects.append(SceneObject(unique, body, joint, _flat(placement), shape, role))


def _urdf_shape(geom: ET.Element, field_name: str, b: _Build) -> Shape | None:
    """The shape of a URDF ``<geometry>`` element (None: a missing mesh, by choice)."""
    child = next(iter(geom), None)
    if child is None:
        raise GeometryError(f'{field_name}: empty <geometry>')
    tag, at = child.tag, child.attrib
    try:
        if tag == 'box':
            return Shape('box', _numbers(at.get('size', '').split(), 3, f'{field_name}.box',
                                         True))
        if tag in ('cylinder', 'capsule'):
            return Shape(tag, _numbers([at.get('radius'), at.get('length')], 2,
                                       f'{field_name}.{tag}', True))
        if tag == 'sphere':
            return Shape('sphere', _numbers([at.get('radius')], 1, f'{field_name}.sphere',
                                            True))
        if tag == 'mesh':
            scale = _numbers((at.get('scale') or '1 1 1').split(), 3, f'{field_name}.scale',
                             True)
            path = resolve_mesh(at.get('filename', ''), b.base_dir, b.spec.package_dirs,
                                f'{field_name}.mesh')
            return Shape('mesh', (), mesh=str(path), scale=scale)
    except GeometryError:
        if tag == 'mesh' and b.spec.missing_mesh == 'capsule':
            b.missing.append(at.get('filename', ''))
            return None
        raise
    raise GeometryError(f'{field_name}: unsupported geometry <{tag}>')


def _origin(el: ET.Element | None) -> pin.SE3:
    if el is None:
        return pin.SE3.Identity()
    xyz = [float(x) for x in (el.get('xyz') or '0 0 0').split()]
    rpy = [float(x) for x in (el.get('rpy') or '0 0 0').split()]
    return se3_of(xyz + rpy)


def _urdf_collisions(b: _Build, urdf_text: str) -> set[str]:
    """Objects of the URDF's ``<collision>`` elements; returns the links that got geometry."""
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise GeometryError(f'robot_description: not valid XML ({exc})') from exc
    model, done = b.model, set()
    for link in root.iter('link'):
        name = link.get('name', '')
        cols = link.findall('collision')
        if not cols or not model.existFrame(name):
            continue
        frame = model.frames[model.getFrameId(name)]
        shapes = []
        for i, col in enumerate(cols):
            geom = col.find('geometry')
            if geom is None:
                raise GeometryError(f'link {name!r}: <collision> without <geometry>')
            shape = _urdf_shape(geom, f'link {name!r} collision[{i}]', b)
            if shape is None:
                shapes = []
                break
            shapes.append((shape, _origin(col.find('origin'))))
        if not shapes:
            continue
        body = b.body_of(frame.parentJoint)
        role = 'spacecraft' if frame.parentJoint == 1 else 'arm'
        for shape, origin in shapes:
            b.add(name, body, frame.parentJoint, frame.placement * origin, shape, role)
        done.add(body)
    return done


def _segments(system: Any, joint: int) -> list[np.ndarray]:
    """Chain segments of ``joint``'s body in its frame: to each child joint, last: to the EE."""
    model = system.model
    ends = [model.jointPlacements[k].translation for k in range(model.njoints)
            if model.parents[k] == joint]
    if joint == system.last_joint:
        ends.append(model.frames[system.ee_id].placement.translation)
    return [np.asarray(p, dtype=float) for p in ends if np.linalg.norm(p) > 1e-6]


def _capsule_along(p: np.ndarray, radius: float) -> Shape:
    length = float(np.linalg.norm(p))
    rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), p / length).toRotationMatrix()
    rpy = pin.rpy.matrixToRpy(rot)
    return Shape('capsule', (radius, length), tuple(float(x) for x in np.r_[0.5 * p, rpy]))


def _chain_capsules(b: _Build, done: set[str]) -> None:
    """Capsules for every arm body without collision geometry (joint origin to joint origin)."""
    system, model = b.system, b.model
    for j in range(2, model.njoints):
        body = b.body_of(j)
        if body in done:
            continue
        mass = float(model.inertias[j].mass)
        segs = _segments(system, j)
        for k, p in enumerate(segs):
            length = float(np.linalg.norm(p))
            r = b.spec.link_radius or default_link_radius(mass, length)
            shape = _capsule_along(p, r)
            b.add(body if len(segs) == 1 else f'{body}_{k}', body, j, shape.placement(), shape,
                  'arm')
        if segs:
            b.capsule_links.append(body)


def _adjacency(b: _Build) -> dict[str, frozenset[str]]:
    """Bodies adjacent in the joint tree, passing through bodies without geometry."""
    model = b.model
    with_geom = {o.joint for o in b.objects if o.joint >= 1}

    def geometric_parent(j: int) -> int:
        p = model.parents[j]
        while p > 1 and p not in with_geom:
            p = model.parents[p]
        return p

    adj: dict[str, set[str]] = {}
    for j in range(2, model.njoints):
        p = geometric_parent(j)
        if p < 1:
            continue
        a, c = b.body_of(j), b.body_of(p)
        adj.setdefault(a, set()).add(c)
        adj.setdefault(c, set()).add(a)
    return {k: frozenset(v) for k, v in adj.items()}


def _srdf_pairs(path: str) -> set[frozenset[str]]:
    p = Path(path)
    if not p.is_file():
        raise GeometryError(f'geometry.srdf: no such file {path!r}')
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise GeometryError(f'geometry.srdf: not valid XML ({exc})') from exc
    return {frozenset((d.get('link1', ''), d.get('link2', '')))
            for d in root.iter('disable_collisions')}


def build_scene(system: Any, spec: GeometrySpec | None = None, urdf_text: str = '',
                base_dir: Path | None = None) -> CollisionScene:
    """The collision scene of ``system`` (a :class:`FreeFloatingManipulator`).

    ``urdf_text``: the URDF the model was built from (its ``<collision>`` elements; '' for a DH
    model).  Links without collision geometry get capsules along the chain, with a warning naming
    them; without a spacecraft body the base has only its URDF geometry (a note says so).
    """
    spec = spec or GeometrySpec()
    b = _Build(system, spec, base_dir)
    done = _urdf_collisions(b, urdf_text) if urdf_text and spec.urdf_collision else set()
    _chain_capsules(b, done)
    if b.missing:
        b.warnings.append(f'collision geometry: {len(b.missing)} meshes not found (e.g. '
                          f'{b.missing[0]!r}; searched {list(spec.package_dirs)}): their links '
                          'use capsules instead (geometry.missing_mesh: capsule)')
    if b.capsule_links:
        how = (f'radius {spec.link_radius:g} m' if spec.link_radius
               else 'radius from mass and length, geometry.link_radius to set it')
        b.warnings.append(f'collision geometry: no <collision> for links {b.capsule_links}; '
                          f'capsules along the chain are used ({how})')
    for i, part in enumerate(spec.spacecraft):
        b.add('spacecraft' if len(spec.spacecraft) == 1 else f'spacecraft_{i}', 'spacecraft', 1,
              part.placement(), part, 'spacecraft')
    if not spec.spacecraft and not any(o.joint == 1 for o in b.objects):
        b.notes.append('collision geometry: no spacecraft body (geometry.spacecraft): the arm is '
                       'not checked against the spacecraft')
    for name, shape in spec.obstacles:
        b.add(name, name, 0, shape.placement(), shape, 'obstacle')
    disabled = {frozenset(p) for p in spec.disabled_pairs}
    if spec.srdf:
        disabled |= _srdf_pairs(spec.srdf)
    adjacency = _adjacency(b)
    base_body = b.body_of(1)
    if spec.spacecraft:                   # the spacecraft body is the base's: same neighbours
        adjacency = dict(adjacency)
        adjacency['spacecraft'] = adjacency.get(base_body, frozenset())
        for k in adjacency['spacecraft']:
            adjacency[k] = adjacency.get(k, frozenset()) | {'spacecraft'}
    return _scene(b.objects, adjacency, frozenset(disabled), system.last_joint, b.notes,
                  b.warnings)
