"""The tabletop scene: table, target box, object sets and the two GIGA layouts.

Object sets
-----------
``train`` and ``test`` name the fixed split in ``sim_assets/object_sets.json`` (made by
``scripts/make_primitives.py``; see ``sim_assets/README.md``): procedural primitives plus
pybullet_data ``random_urdfs`` at globalScaling 0.5. Anything else is read as a folder of URDFs
or a glob (``'my_objects/*.urdf'``), loaded at ``scale``.

Layouts
-------
* ``pile``: objects dropped one by one from 20 cm with a uniformly random orientation into a
  temporary box around the workspace centre, which is then removed and the pile settles.
* ``packed``: objects upright (as their URDF defines), random yaw, placed without contact.

Objects that end outside the workspace are removed and counted.
"""

from __future__ import annotations

import glob
import json
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet_data
import trimesh

from grasp_mars.constants import (
    BOX_CENTER_WORLD_M,
    BOX_GLOBAL_SCALING,
    BOX_INNER_HALF_EXTENT_M,
    OBJECTS_PER_ROUND,
    PHYSICS_HZ,
    PHYSICS_HZ_RANGE,
    TABLE_TOP_Z_M,
    WORKSPACE_ORIGIN_WORLD_M,
    WORKSPACE_SIZE_M,
)
from grasp_mars.geometry import in_workspace
from grasp_mars.sim.world import World

ASSETS_DIR = Path(__file__).resolve().parents[2] / "sim_assets"
OBJECT_SETS_JSON = ASSETS_DIR / "object_sets.json"
LAYOUTS = ("pile", "packed")
PILE_BOX_HALF_M = 0.12
"""Inner half-size of the temporary box a pile is dropped into."""
PILE_DROP_HALF_M = 0.08
"""Objects are dropped at the box centre +- this in x and y."""


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    urdf_path: str
    scale: float


def _resolve_urdf(entry: str) -> str:
    if entry.startswith("pybullet_data:"):
        return str(Path(pybullet_data.getDataPath()) / entry.split(":", 1)[1])
    return str(ASSETS_DIR / entry)


OBJECT_SETS = ("train", "test", "unseen")
"""The named object sets of ``sim_assets/object_sets.json`` (sim_assets/README.md)."""


def load_object_set(objects: str, scale: float = 1.0) -> list[ObjectSpec]:
    """``train`` | ``test`` | ``unseen`` (the held-out family) | a folder of URDFs | a glob of
    URDFs -> object specs.

    Every URDF is checked up front (:func:`validate_urdf`) so that a bad file is a one-line
    error naming it before any output folder exists, not a PyBullet traceback mid-run. Raises
    ValueError when nothing matches or a URDF is malformed, FileNotFoundError when the path or
    a mesh a URDF refers to does not exist."""
    if objects in OBJECT_SETS:
        sets = json.loads(OBJECT_SETS_JSON.read_text())
        specs = [ObjectSpec(e["name"], _resolve_urdf(e["urdf"]), e["scale"]) for e in sets[objects]]
    else:
        path = Path(objects).expanduser()
        if path.is_dir():
            files = sorted(str(f) for f in path.rglob("*.urdf"))
        elif not glob.has_magic(str(path)) and not path.exists():
            raise FileNotFoundError(f"scene.objects {objects!r}: no such file or folder")
        else:
            files = sorted(glob.glob(str(path), recursive=True))
            files = [f for f in files if f.endswith(".urdf")]
        if not files:
            raise ValueError(f"object set {objects!r} matches no URDF file")
        specs = [ObjectSpec(Path(f).stem, f, scale) for f in files]
    for spec in specs:
        validate_urdf(spec.urdf_path)
    return specs


MESH_EXTENSIONS = (".obj", ".stl", ".dae", ".cdf", ".vtk")
"""The mesh formats PyBullet's URDF importer reads; it refuses a URDF naming any other."""


def _mesh_candidates(urdf_path: Path, filename: str) -> list[Path]:
    """Where PyBullet looks for a URDF's mesh (UrdfFindMeshFile): next to the URDF and in its
    parent folders, relative to the working directory and pybullet_data, after dropping a
    ``package://`` or ``model://`` prefix. Erring on the lenient side keeps every URDF that
    PyBullet loads accepted."""
    for prefix in ("package://", "model://"):
        if filename.startswith(prefix):
            filename = filename[len(prefix) :]
            break
    if Path(filename).is_absolute():
        return [Path(filename)]
    here = Path(urdf_path).resolve().parent
    cwd = Path.cwd()
    bases = [here, *here.parents, cwd, *list(cwd.parents)[:5], Path(pybullet_data.getDataPath())]
    return [b / filename for b in bases]


def validate_urdf(urdf_path: str) -> None:
    """Parse one object URDF the way PyBullet will need it, and say what is wrong in one line:
    not XML, no ``<robot>`` root or ``<link>``, a mesh of a format PyBullet cannot read, or a
    mesh file that is not there (PyBullet itself only prints a warning and fails later with
    "Cannot load URDF file", which names neither the file nor the reason)."""
    where = f"scene.objects: {urdf_path}"
    try:
        key = (urdf_path, os.stat(urdf_path).st_mtime_ns)
        if key in _VALID_URDFS:
            return
        root = ET.parse(urdf_path).getroot()
    except ET.ParseError as e:
        raise ValueError(f"{where} is not valid XML ({' '.join(str(e).split())})") from None
    except OSError as e:
        raise FileNotFoundError(f"{where} cannot be read ({e.strerror or e})") from None
    if root.tag != "robot":
        raise ValueError(f"{where} is not a URDF (root element <{root.tag}>, expected <robot>)")
    if not root.findall("link"):
        raise ValueError(f"{where} has no <link>")
    for mesh in root.iter("mesh"):
        filename = (mesh.get("filename") or "").strip()
        if not filename:
            raise ValueError(f"{where} has a <mesh> without a filename")
        if os.path.splitext(filename)[1].lower() not in MESH_EXTENSIONS:
            raise ValueError(
                f"{where} refers to mesh {filename!r}, whose format PyBullet cannot read "
                f"(use one of {', '.join(MESH_EXTENSIONS)})"
            )
        if not any(c.is_file() for c in _mesh_candidates(Path(urdf_path), filename)):
            raise FileNotFoundError(
                f"{where} refers to mesh {filename!r}, which does not exist "
                "(looked next to the URDF and in its parent folders)"
            )
    _VALID_URDFS.add(key)


_VALID_URDFS: set[tuple[str, int]] = set()
"""(URDF, mtime) pairs already validated: the generate CLI checks the set, then each (forked)
worker's cell loads it again."""


@dataclass
class SceneConfig:
    """What a round's scene looks like."""

    layout: str = "pile"
    """pile | packed (GIGA's two layouts) | mixed (each round packed with probability
    packed_fraction, else a pile: data that covers both)."""
    packed_fraction: float = 0.5
    """The share of packed rounds (layout=mixed only)."""
    objects: str = "test"
    """train | test | unseen (a whole family of shapes held out of both, the L shapes) | a folder
    or glob of URDFs."""
    num_objects: int = OBJECTS_PER_ROUND
    """Objects placed per round."""
    object_scale: float = 1.0
    """globalScaling for URDFs given by folder or glob (train/test carry their own scale)."""
    physics_hz: int = PHYSICS_HZ
    """Physics steps per sim second, 240 (GIGA's benchmark rate). 120 runs an evaluation in
    0.4-0.75 of the wall time for quick loops, but compare figures only at one rate: there the
    heightmap rule grasped 0.045 less on the same scenes, the oracle and MARS-TD3-BC about 0.01
    more (docs/cell-and-executor.md)."""

    def validate(self) -> None:
        """Refuse a scene the cell cannot build faithfully (one-line ValueError naming the
        flag), before any output folder is made."""
        if self.layout not in (*LAYOUTS, "mixed"):
            raise ValueError(
                f"scene.layout must be one of {(*LAYOUTS, 'mixed')}, got {self.layout!r}"
            )
        if not 0.0 <= self.packed_fraction <= 1.0:
            raise ValueError(f"scene.packed_fraction must be in [0, 1], got {self.packed_fraction}")
        if not 1 <= self.num_objects <= OBJECTS_PER_ROUND:
            # privileged.objects keeps OBJECTS_PER_ROUND slots: further objects
            # would be in the scene (and graspable) but missing from the privileged state
            raise ValueError(
                f"scene.num_objects must be in 1..{OBJECTS_PER_ROUND}, got {self.num_objects}"
            )
        if not (math.isfinite(self.object_scale) and self.object_scale > 0):
            raise ValueError(f"scene.object_scale must be > 0, got {self.object_scale}")
        lo, hi = PHYSICS_HZ_RANGE
        if not (isinstance(self.physics_hz, int) and lo <= self.physics_hz <= hi):
            raise ValueError(
                f"scene.physics_hz must be an integer in {lo}..{hi}, got {self.physics_hz}"
            )


@dataclass
class SceneObject:
    body: int
    spec: ObjectSpec
    vertices_body_m: np.ndarray  # (N, 3) points on the collision hull, body frame


@dataclass
class Scene:
    """The objects of one round in a :class:`World` (built by :func:`build_scene`)."""

    world: World
    objects: dict[int, SceneObject] = field(default_factory=dict)
    box_body: int = -1
    table_body: int = -1
    lost_on_setup: int = 0
    layout: str = "pile"
    """The layout this round was built in (a mixed config draws one per round)."""

    def pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Position ``(3,)`` and rotation matrix ``(3, 3)`` of an object in the world."""
        pos, quat = self.world.p.getBasePositionAndOrientation(body)
        rot = np.array(self.world.p.getMatrixFromQuaternion(quat)).reshape(3, 3)
        return np.asarray(pos), rot

    def vertices_world(self, body: int) -> np.ndarray:
        pos, rot = self.pose(body)
        return self.objects[body].vertices_body_m @ rot.T + pos

    def remove(self, body: int) -> None:
        self.world.p.removeBody(body)
        del self.objects[body]

    def in_workspace(self, body: int) -> bool:
        return in_workspace(self.pose(body)[0])

    def in_box(self, body: int) -> bool:
        pos, _ = self.pose(body)
        d = np.abs(pos[:2] - np.asarray(BOX_CENTER_WORLD_M[:2]))
        return bool(np.all(d <= BOX_INNER_HALF_EXTENT_M) and pos[2] < 0.15)

    def remove_outside(self, skip: frozenset | set = frozenset()) -> tuple[list[str], list[str]]:
        """Remove objects that are in the box or out of the workspace, except the bodies in
        ``skip`` (held or falling: not yet anywhere); returns their names as ``(in_box, lost)``."""
        in_box, lost = [], []
        for body in list(self.objects):
            if body in skip:
                continue
            if self.in_box(body):
                in_box.append(self.objects[body].spec.name)
                self.remove(body)
            elif not self.in_workspace(body):
                lost.append(self.objects[body].spec.name)
                self.remove(body)
        return in_box, lost

    def settle(self, max_s: float = 2.0, lin_tol: float = 0.01, ang_tol: float = 0.2) -> None:
        """Step until every object is (nearly) at rest, at most ``max_s``."""
        p = self.world.p
        check_every = 24
        for _ in range(int(max_s / self.world.dt_s / check_every)):
            self.world.step(check_every)
            moving = False
            for body in self.objects:
                lin, ang = p.getBaseVelocity(body)
                if np.linalg.norm(lin) > lin_tol or np.linalg.norm(ang) > ang_tol:
                    moving = True
                    break
            if not moving:
                return

    def environment_state(self) -> dict[str, np.ndarray]:
        """Privileged object poses: names, positions ``(K, 3)``, quaternions ``(K, 4)``."""
        bodies = sorted(self.objects)
        p = self.world.p
        poses = [p.getBasePositionAndOrientation(b) for b in bodies]
        return {
            "bodies": np.asarray(bodies, dtype=np.int64),
            "position_m": np.asarray([x[0] for x in poses]).reshape(-1, 3),
            "quaternion_xyzw": np.asarray([x[1] for x in poses]).reshape(-1, 4),
        }


def _load_fixed_cell(world: World) -> tuple[int, int]:
    p = world.p
    half = [0.5, 0.6, 0.025]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.5, 0.4, 1])
    table = p.createMultiBody(0, col, vis, basePosition=[0.3, -0.1, TABLE_TOP_Z_M - half[2]])
    box = p.loadURDF(
        "tray/traybox.urdf",
        basePosition=BOX_CENTER_WORLD_M,
        globalScaling=BOX_GLOBAL_SCALING,
        useFixedBase=True,
    )
    return table, box


def _load_object(world: World, spec: ObjectSpec, pos, quat) -> SceneObject:
    p = world.p
    body = p.loadURDF(
        spec.urdf_path, basePosition=pos, baseOrientation=quat, globalScaling=spec.scale
    )
    key = (spec.urdf_path, spec.scale)
    parts = None if key in _HULL_POINTS_CACHE else collision_parts(spec.urdf_path, spec.scale)
    if parts is not None:  # a compound of convex parts: each part's own hull
        _HULL_POINTS_CACHE[key] = np.vstack(
            [_hull_surface_points(v, HULL_SAMPLES // len(parts)) for v in parts]
        )
    if key not in _HULL_POINTS_CACHE:
        _, verts = p.getMeshData(body, -1)
        verts = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
        if len(verts) == 0:  # a primitive shape: fall back to its AABB corners at the origin
            p.resetBasePositionAndOrientation(body, [0, 0, 0], [0, 0, 0, 1])
            lo, hi = (np.asarray(x) for x in p.getAABB(body))
            verts = np.array(np.meshgrid(*zip(lo, hi, strict=True))).T.reshape(-1, 3)
            p.resetBasePositionAndOrientation(body, pos, quat)
        _HULL_POINTS_CACHE[key] = _hull_surface_points(verts)
    return SceneObject(body, spec, _HULL_POINTS_CACHE[key])


HULL_SAMPLES = 1500
_HULL_POINTS_CACHE: dict[tuple[str, float], np.ndarray] = {}
"""Body-frame hull points per (URDF, scale): they never change, so each object's are made once
per process."""


def collision_parts(urdf_path: str, scale: float) -> list[np.ndarray] | None:
    """The vertices ``(N_k, 3)`` (body frame, scaled) of each convex part of a URDF whose
    collision mesh is an OBJ of several objects (``o`` lines), as PyBullet collides it: one
    convex hull per part (a concave shape such as an L, like pybullet_data's ``*_vhacd.obj``).
    None for a single mesh (collided as one hull) or a collision that is no OBJ file.

    Only grasp_mars's own assets (``sim_assets/``) are read this way. pybullet_data's
    random_urdfs are OBJs of several objects too (so PyBullet collides them part by part), but
    their grasp geometry has always been the whole mesh's hull, and changing it changes every
    privileged grasp on them: that is left for a measured change of its own."""
    urdf = Path(urdf_path)
    if ASSETS_DIR.resolve() not in urdf.resolve().parents:
        return None
    m = re.search(r"<collision>.*?<mesh filename=\"([^\"]+)\"", urdf.read_text(), flags=re.S)
    if m is None or not m.group(1).endswith(".obj") or not (urdf.parent / m.group(1)).is_file():
        return None
    parts: list[list[list[float]]] = []
    for line in (urdf.parent / m.group(1)).read_text().splitlines():
        if line.startswith("o "):
            parts.append([])
        elif line.startswith("v ") and parts:
            parts[-1].append([float(x) for x in line.split()[1:4]])
    if len(parts) < 2:
        return None
    return [np.asarray(v, dtype=np.float64) * scale for v in parts]


def _hull_surface_points(verts: np.ndarray, samples: int = HULL_SAMPLES) -> np.ndarray:
    """Dense points on the convex hull of ``verts`` (plus the hull's corners). PyBullet collides
    a dynamic mesh as its convex hull, and the coarse meshes of random_urdfs leave wide gaps
    between vertices, so grasp geometry is computed on these points instead."""
    try:
        hull = trimesh.convex.convex_hull(verts)
        pts = trimesh.sample.sample_surface_even(hull, samples, seed=0)[0]
        return np.vstack([np.asarray(hull.vertices), np.asarray(pts)])
    except Exception:  # degenerate (flat) point sets: keep the raw vertices
        return verts


def _random_quaternion(rng: np.random.Generator) -> list[float]:
    q = rng.normal(size=4)
    return list(q / np.linalg.norm(q))


def _yaw_quaternion(yaw: float) -> list[float]:
    return [0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2))]


def build_scene(
    world: World, config: SceneConfig, object_set: list[ObjectSpec], rng: np.random.Generator
) -> Scene:
    """Load table, box and ``config.num_objects`` objects drawn from ``object_set`` in the
    chosen layout. The world must be freshly reset (the arm may already be loaded)."""
    config.validate()
    table, box = _load_fixed_cell(world)
    scene = Scene(world=world, box_body=box, table_body=table)
    layout = config.layout
    if layout == "mixed":  # drawn first; the fixed layouts draw nothing here
        layout = "packed" if rng.random() < config.packed_fraction else "pile"
    scene.layout = layout
    picks = rng.choice(
        len(object_set), size=config.num_objects, replace=len(object_set) < config.num_objects
    )
    specs = [object_set[i] for i in picks]
    center = np.asarray(WORKSPACE_ORIGIN_WORLD_M) + WORKSPACE_SIZE_M / 2
    if layout == "pile":
        _pile(world, scene, specs, rng, center)
    else:
        _packed(world, scene, specs, rng, center)
    scene.settle(max_s=2.0)
    _, lost = scene.remove_outside()
    scene.lost_on_setup = len(lost)
    return scene


def _pile(world, scene, specs, rng, center) -> None:
    p = world.p
    half_inner, wall_t, wall_h = PILE_BOX_HALF_M, 0.01, 0.12
    walls = []
    for axis in (0, 1):
        for sign in (-1, 1):
            he = (
                [wall_t, half_inner + wall_t, wall_h]
                if axis == 0
                else [half_inner + wall_t, wall_t, wall_h]
            )
            pos = [center[0], center[1], wall_h]
            pos[axis] += sign * (half_inner + wall_t)
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=he)
            walls.append(p.createMultiBody(0, col, -1, basePosition=pos))
    for spec in specs:
        xy = center[:2] + rng.uniform(-PILE_DROP_HALF_M, PILE_DROP_HALF_M, size=2)
        obj = _load_object(world, spec, [xy[0], xy[1], 0.20], _random_quaternion(rng))
        scene.objects[obj.body] = obj
        world.step(int(0.35 / world.dt_s))
    scene.settle(max_s=1.0)
    for w in walls:
        p.removeBody(w)


def _packed(world, scene, specs, rng, center) -> None:
    margin = 0.035
    placed: list[tuple[np.ndarray, np.ndarray]] = []  # xy AABBs
    for spec in specs:
        yaw = rng.uniform(0, 2 * np.pi)
        quat = _yaw_quaternion(yaw)
        obj = _load_object(world, spec, [0, 0, -1.0], quat)
        rot = np.array(world.p.getMatrixFromQuaternion(quat)).reshape(3, 3)
        verts = obj.vertices_body_m @ rot.T
        lo_v, hi_v = verts.min(0), verts.max(0)
        for _ in range(100):
            xy = center[:2] + rng.uniform(-0.15 + margin, 0.15 - margin, size=2)
            lo, hi = xy + lo_v[:2], xy + hi_v[:2]
            if all(np.any(lo > h + 0.01) or np.any(hi < low - 0.01) for low, h in placed):
                break
        else:  # no free spot: leave it out of this round
            world.p.removeBody(obj.body)
            continue
        placed.append((lo, hi))
        z = TABLE_TOP_Z_M - lo_v[2] + 0.002
        world.p.resetBasePositionAndOrientation(obj.body, [xy[0], xy[1], z], quat)
        scene.objects[obj.body] = obj
