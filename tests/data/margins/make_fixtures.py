"""Regenerate the margin-stage fixtures in this folder (seeded; run from the repo root).

python tests/data/margins/make_fixtures.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

from safeplan.pose.charts import Pose
from safeplan.pose.rotations import exp_so3
from safeplan.pose.synthetic import box_features

HERE = Path(__file__).parent
SIZE = (0.12, 0.08, 0.05)


def main() -> None:
    rng = np.random.default_rng(20240603)
    pose = Pose(exp_so3(np.radians([2.0, -1.0, 30.0])), np.array([0.5, 0.1, 0.3]))
    kinds = ["face", "face", "face", "edge", "vertex"]
    feats = box_features(rng, SIZE, pose, kinds)
    scen = {
        "space": "se3",
        "chart": "local",
        "frame": "world",
        "description": "box on a table sensed by 5 features (margin-stage tests)",
        "object": {"box": {"size": list(SIZE)}},
        "features": feats,
    }
    (HERE / "box_scenario.json").write_text(json.dumps(scen, indent=1))
    scen_mesh = dict(
        scen,
        object={"mesh": {"path": "l_bracket.stl"}},
        description="same data, object given as a non-convex mesh",
    )
    (HERE / "mesh_scenario.json").write_text(json.dumps(scen_mesh, indent=1))
    scen_cyl = dict(
        scen,
        object={"cylinder": {"radius": 0.03, "length": 0.05}},
        description="same data, object given as a cylinder",
    )
    (HERE / "cylinder_scenario.json").write_text(json.dumps(scen_cyl, indent=1))
    (HERE / "no_object_scenario.json").write_text(
        json.dumps({k: v for k, v in scen.items() if k != "object"}, indent=1)
    )
    one = dict(scen, features=[feats[0]], description="a single face: slides and spin are free")
    (HERE / "unbounded_scenario.json").write_text(json.dumps(one, indent=1))

    # an L-shaped bracket (non-convex): an L profile in x-z extruded along y
    prof = np.array(
        [
            [-0.06, -0.025],
            [0.06, -0.025],
            [0.06, 0.025],
            [0.04, 0.025],
            [0.04, -0.005],
            [-0.06, -0.005],
        ]
    )
    verts = np.vstack(
        [np.column_stack([prof[:, 0], np.full(6, y), prof[:, 1]]) for y in (-0.04, 0.04)]
    )
    cap = [(0, 1, 4), (0, 4, 5), (1, 2, 3), (1, 3, 4)]
    faces = [f for f in cap] + [(a + 6, c + 6, b + 6) for a, b, c in cap]
    for i in range(6):
        j = (i + 1) % 6
        faces += [(i, j + 6, j), (i, i + 6, j + 6)]
    bracket = trimesh.Trimesh(verts, faces, process=True)
    trimesh.repair.fix_normals(bracket)
    assert bracket.is_watertight and bracket.volume > 0
    bracket.export(HERE / "l_bracket.stl")
    # a small convex mesh obstacle (an octahedron-ish rock) as OBJ
    rock = trimesh.creation.icosphere(subdivisions=1, radius=0.04)
    rock.apply_scale((1.0, 0.7, 0.5))
    rock.export(HERE / "rock.obj")


if __name__ == "__main__":
    main()
