"""Build grasp_mars's simulation assets into ``sim_assets/`` (deterministic; safe to re-run).

* ``primitives/``: boxes, cylinders, capsules and spheres sized for the xArm gripper
  (8.9 cm open), made with trimesh, each an OBJ + URDF.
* ``xarm6_kinematics.urdf``: pybullet_data's xArm6 without ``<transmission>`` elements, which
  pytorch-kinematics cannot parse.
* ``object_sets.json``: the fixed train / test split of objects (see sim_assets/README.md).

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
"""A random_urdf is kept when, at scale 0.5, its smallest extent is >= 2 cm (thinner plates lying
flat slip out of a fixed top-down parallel gripper) and its middle
extent <= 7 cm (so some resting orientation fits the 8.9 cm open gripper with margin)."""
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
    raise ValueError(kind)


def write_primitives() -> list[dict]:
    rng = np.random.default_rng(SEED)
    out_dir = ROOT / "primitives"
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for kind in ("box", "cylinder", "capsule", "sphere"):
        for k in range(PER_KIND):
            name = f"{kind}_{k:02d}"
            mesh = make_primitive(kind, rng)
            mesh.apply_translation(-mesh.center_mass)  # link origin = centre of mass
            mass = DENSITY_KG_M3 * mesh.volume
            inertia = mesh.moment_inertia * DENSITY_KG_M3  # trimesh assumes density 1
            mesh.export(out_dir / f"{name}.obj")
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
                    "split": "test" if k % TEST_EVERY == 0 else "train",
                }
            )
    return entries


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


def main() -> None:
    ROOT.mkdir(exist_ok=True)
    write_kinematics_urdf()
    entries = write_primitives() + random_urdf_entries()
    sets = {
        "train": [e for e in entries if e["split"] == "train"],
        "test": [e for e in entries if e["split"] == "test"],
    }
    for split in sets.values():
        for e in split:
            del e["split"]
    (ROOT / "object_sets.json").write_text(json.dumps(sets, indent=1) + "\n")
    print({k: len(v) for k, v in sets.items()})


if __name__ == "__main__":
    main()
