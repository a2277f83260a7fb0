"""Build grasp_mars's simulation assets into ``sim_assets/`` (deterministic; safe to re-run).

* ``primitives/``: boxes, cylinders, capsules and spheres sized for the xArm gripper
  (8.9 cm open), and the elongated families a turning wrist needs (bars, slabs, sticks, L
  shapes, aspect ratios up to 8, lying with their long axis along x), made with trimesh, each
  an OBJ + URDF.
* ``xarm6_kinematics.urdf``: pybullet_data's xArm6 without ``<transmission>`` elements, which
  pytorch-kinematics cannot parse.
* ``render_proxies/``: a convex hull of each visual mesh of pybullet_data's
  ``xarm/xarm6_with_gripper.urdf`` (2,500-26,000 triangles a link, 34-322 as hulls of its
  vertices snapped to a 5 mm grid): the cell renders these low-polygon stand-ins for the arm,
  so the self filter costs about 1.6 plain renders instead of 15 (``grasp_mars.sim.robot``).
* ``object_sets.json``: the fixed train / test split of objects, and the held-out family
  (``unseen``: a kind of shape never trained on; see sim_assets/README.md).

    python scripts/make_primitives.py
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pybullet_data
import trimesh

ROOT = Path(__file__).resolve().parents[1] / "sim_assets"
SEED = 0
PER_KIND = 10
TEST_EVERY = 5
"""Object k of a family (k-th primitive of a kind, random_urdf id k) is a test object when
k % 5 == 0, a training object otherwise."""
RANDOM_URDF_SCALE = 0.5
DEGENERATE_RANDOM_URDFS = {168, 295, 297, 602, 824}
"""NaN vertices (168) or discs thinner than 1.5 mm."""
MIN_THICKNESS_M = 0.02
MAX_GRASP_WIDTH_M = 0.07
"""A random_urdf is kept when, at scale 0.5, its smallest extent is >= 2 cm and its middle
extent <= 7 cm (so some resting orientation fits the 8.9 cm open gripper with margin). The
thinner plates are still out: a turning wrist grasps them in piles (the oracle 0.983 on the
unfiltered set, 10 rounds), but packed rounds stand each object as its URDF is authored, and
plates standing on edge topple onto their neighbours (tests/test_sim.py's packed scene touches
with them in); they come back with a packed layout that lays them down."""
MAX_LENGTH_M = 0.12
"""Longest extent of an elongated primitive (the workspace is 30 cm across)."""
FAMILIES = ("box", "cylinder", "capsule", "sphere", "bar", "slab", "stick", "ell")
"""Primitive kinds, 10 of each."""
UNSEEN_FAMILY = "ell"
"""The family held out whole: no L shape is in the train or test split; all ten are the
``unseen`` set, a kind of shape no policy trained on."""
DENSITY_KG_M3 = 500.0

URDF_TEMPLATE = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="{name}">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="{mass:.5f}"/>
      <inertia ixx="{ixx:.3e}" ixy="0" ixz="0" iyy="{iyy:.3e}" iyz="0" izz="{izz:.3e}"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="{name}.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="{r:.2f} {g:.2f} {b:.2f} 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="{name}.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
"""


def make_primitive(kind: str, rng: np.random.Generator) -> trimesh.Trimesh:
    if kind == "box":
        return trimesh.creation.box(
            extents=[rng.uniform(0.02, 0.06), rng.uniform(0.02, 0.06), rng.uniform(0.025, 0.07)]
        )
    if kind == "cylinder":
        return trimesh.creation.cylinder(
            radius=rng.uniform(0.015, 0.03), height=rng.uniform(0.03, 0.08), sections=24
        )
    if kind == "capsule":
        return trimesh.creation.capsule(
            radius=rng.uniform(0.012, 0.025), height=rng.uniform(0.02, 0.05), count=[16, 16]
        )
    if kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=rng.uniform(0.02, 0.03))
    if kind == "bar":  # a square-ish beam 6-12 cm long, 3-8 times as long as wide
        length = rng.uniform(0.06, MAX_LENGTH_M)
        w = rng.uniform(max(0.015, length / 8), min(0.03, length / 3))
        return trimesh.creation.box(extents=[length, w * rng.uniform(0.9, 1.2), w])
    if kind == "slab":  # a flat plate lying down, 0.8-1.5 cm thick, 2-4 times as long as wide
        width = rng.uniform(0.025, 0.045)
        length = min(width * rng.uniform(2.0, 4.0), MAX_LENGTH_M)
        return trimesh.creation.box(extents=[length, width, rng.uniform(0.008, 0.015)])
    if kind == "stick":  # a thin cylinder lying along x, 5-8 times as long as thick
        r = rng.uniform(0.007, 0.012)
        length = min(2 * r * rng.uniform(5.0, 8.0), MAX_LENGTH_M)
        mesh = trimesh.creation.cylinder(radius=r, height=length, sections=20)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        return mesh
    raise ValueError(kind)


def make_ell(rng: np.random.Generator) -> list[trimesh.Trimesh]:
    """An L lying flat: two bars (each arm 3-6 times as long as wide) that touch, not overlap,
    as two convex parts (PyBullet collides each part's hull, so the L stays concave)."""
    w = rng.uniform(0.015, 0.025)
    h = w * rng.uniform(0.8, 1.2)
    a = min(w * rng.uniform(3.0, 6.0), MAX_LENGTH_M)
    b = min(w * rng.uniform(3.0, 6.0), MAX_LENGTH_M)
    long = trimesh.creation.box(extents=[a, w, h])
    long.apply_translation([a / 2, w / 2, 0])
    short = trimesh.creation.box(extents=[w, b - w, h])
    short.apply_translation([w / 2, w + (b - w) / 2, 0])
    return [long, short]


def write_obj(parts: list[trimesh.Trimesh], path: Path) -> None:
    """One OBJ with an ``o`` object per part."""
    lines, offset = [], 0
    for i, part in enumerate(parts):
        lines.append(f"o part{i}")
        lines += ["v {:.6f} {:.6f} {:.6f}".format(*v) for v in part.vertices]
        lines += ["f {} {} {}".format(*(f + 1 + offset)) for f in part.faces]
        offset += len(part.vertices)
    path.write_text("\n".join(lines) + "\n")


def write_primitives() -> list[dict]:
    rng = np.random.default_rng(SEED)
    out_dir = ROOT / "primitives"
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for kind in FAMILIES:
        for k in range(PER_KIND):
            name = f"{kind}_{k:02d}"
            parts = make_ell(rng) if kind == "ell" else [make_primitive(kind, rng)]
            mesh = trimesh.util.concatenate(parts)  # disjoint closed parts: mass adds up
            centre = mesh.center_mass
            for part in parts:
                part.apply_translation(-centre)  # link origin = centre of mass
            mesh.apply_translation(-centre)
            mass = DENSITY_KG_M3 * mesh.volume
            inertia = mesh.moment_inertia * DENSITY_KG_M3  # trimesh assumes density 1
            if len(parts) == 1:
                mesh.export(out_dir / f"{name}.obj")
            else:
                write_obj(parts, out_dir / f"{name}.obj")
            r, g, b = rng.uniform(0.2, 0.9, 3)
            (out_dir / f"{name}.urdf").write_text(
                URDF_TEMPLATE.format(
                    name=name,
                    mass=mass,
                    ixx=inertia[0, 0],
                    iyy=inertia[1, 1],
                    izz=inertia[2, 2],
                    r=r,
                    g=g,
                    b=b,
                )
            )
            entries.append(
                {
                    "name": name,
                    "urdf": f"primitives/{name}.urdf",
                    "scale": 1.0,
                    "split": _split(kind, k),
                }
            )
    return entries


def _split(kind: str, k: int) -> str:
    if kind == UNSEEN_FAMILY:
        return "unseen"
    return "test" if k % TEST_EVERY == 0 else "train"


def random_urdf_entries() -> list[dict]:
    data = Path(pybullet_data.getDataPath()) / "random_urdfs"
    entries = []
    for k in range(1000):
        if k in DEGENERATE_RANDOM_URDFS:
            continue
        urdf = data / f"{k:03d}" / f"{k:03d}.urdf"
        text = urdf.read_text()
        scale = float(re.search(r'scale="([0-9.eE+-]+)', text).group(1)) * RANDOM_URDF_SCALE
        mesh = trimesh.load(urdf.parent / f"{k:03d}.obj", force="mesh")
        v = np.asarray(mesh.vertices) * scale
        if not np.all(np.isfinite(v)):
            continue
        a, b, _c = np.sort(v.max(0) - v.min(0))
        if a < MIN_THICKNESS_M or b > MAX_GRASP_WIDTH_M:
            continue
        entries.append(
            {
                "name": f"random_{k:03d}",
                "urdf": f"pybullet_data:random_urdfs/{k:03d}/{k:03d}.urdf",
                "scale": RANDOM_URDF_SCALE,
                "split": "test" if k % TEST_EVERY == 0 else "train",
            }
        )
    return entries


def write_kinematics_urdf() -> None:
    src = (Path(pybullet_data.getDataPath()) / "xarm" / "xarm6_robot.urdf").read_text()
    clean = re.sub(r"<transmission.*?</transmission>\s*", "", src, flags=re.S)
    clean = re.sub(r"<\?xml.*?\?>\s*", "", clean)
    (ROOT / "xarm6_kinematics.urdf").write_text(
        "<!-- pybullet_data xarm/xarm6_robot.urdf with <transmission> elements stripped "
        "(pytorch-kinematics cannot parse them). Made by scripts/make_primitives.py. -->\n" + clean
    )


XARM_URDF = Path(pybullet_data.getDataPath()) / "xarm" / "xarm6_with_gripper.urdf"
PROXY_DIR = ROOT / "render_proxies"
PROXY_GRID_M = 0.005
"""The render proxies' vertices snap to this grid before their hull is taken: 34-322 triangles
a link (1,666 in all) instead of 30-2,200 for the exact hull (10,000), which a render costs in
proportion to."""


def write_render_proxies() -> None:
    """One OBJ per visual mesh of the arm, its convex hull, named after the mesh's file."""
    PROXY_DIR.mkdir(exist_ok=True)
    urdf = XARM_URDF.read_text()
    visuals = re.findall(r"<visual>.*?</visual>", urdf, flags=re.S)
    for visual in visuals:
        name = re.search(r'<mesh filename="package://([^"]+)"', visual).group(1)
        v = trimesh.load(XARM_URDF.parent / name, force="mesh").vertices
        # the hull of the vertices snapped to a PROXY_GRID_M grid, and of each axis's extremes
        snapped = np.unique(np.round(v / PROXY_GRID_M) * PROXY_GRID_M, axis=0)
        extremes = v[np.r_[v.argmin(0), v.argmax(0)]]
        hull = trimesh.convex.convex_hull(np.vstack([snapped, extremes]))
        hull.export(PROXY_DIR / f"{Path(name).stem}.obj")


def main() -> None:
    ROOT.mkdir(exist_ok=True)
    write_kinematics_urdf()
    write_render_proxies()
    entries = write_primitives() + random_urdf_entries()
    sets = {
        split: [e for e in entries if e["split"] == split] for split in ("train", "test", "unseen")
    }
    for split in sets.values():
        for e in split:
            del e["split"]
    (ROOT / "object_sets.json").write_text(json.dumps(sets, indent=1) + "\n")
    print({k: len(v) for k, v in sets.items()})


if __name__ == "__main__":
    main()
