"""A UR5 holding a can known from a few touches, planned with your own OMPL SimpleSetup.

The robot comes from example-robot-data (URDF + SRDF, `pip install 'safeplan[robots]'`),
the scene is a MoveIt PlanningScene, the can is sensed in the tool frame with
``cylinder`` features (points and normals on its side) and a ``face`` on its lid.
safeplan turns the contacts into guaranteed pose bounds and a swept hull, and its
checker plans and certifies every edge inside an OMPL set-up written here.

Run from the repository root:  python examples/ur5_cylinder.py
"""

import importlib.metadata
import json
import tempfile
from pathlib import Path

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from scipy.spatial.transform import Rotation

from safeplan.io import task_from_dict
from safeplan.pipeline import prepare_grasp
from safeplan.planning import SafetyChecker

# --- the robot: the UR5 of example-robot-data
dist = importlib.metadata.distribution("example-robot-data")
ur = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description")))
robot = {
    "urdf": str(ur / "urdf" / "ur5_robot.urdf"),
    "srdf": str(ur / "srdf" / "ur5.srdf"),
    "package_dirs": [str(ur.parents[2])],
}

# --- the can in the tool frame: radius 33 mm, 120 mm long, its axis along tool0's z.
# The touches were taken with the can slightly off its nominal seat (the true pose).
RADIUS, LENGTH = 0.033, 0.12
rot_true = Rotation.from_rotvec([0.003, 0.004, 0.0]).as_matrix()  # a small tilt
t_true = np.array([0.0006, -0.0004, 0.085])
bounds = {"offset": 0.001, "tilt": float(np.radians(0.5))}
features = []
for angle, height in [(0.2, -0.04), (1.4, 0.03), (2.6, -0.01), (3.7, 0.045), (4.9, 0.0)]:
    n_obj = np.array([np.cos(angle), np.sin(angle), 0.0])
    q_obj = RADIUS * n_obj + np.array([0.0, 0.0, height])
    features.append(
        {
            "kind": "cylinder",
            "model": {"point": [0, 0, 0], "axis": [0, 0, 1], "radius": RADIUS},
            "point": (rot_true @ q_obj + t_true).tolist(),
            "normal": (rot_true @ n_obj).tolist(),
            "bounds": bounds,
        }
    )
lid = np.array([0.01, -0.005, LENGTH / 2])
features.append(
    {
        "kind": "face",
        "model": {"normal": [0, 0, 1], "offset": LENGTH / 2},
        "point": (rot_true @ lid + t_true).tolist(),
        "normal": (rot_true @ np.array([0.0, 0.0, 1.0])).tolist(),
        "bounds": bounds,
    }
)


# --- the scene: a MoveIt PlanningScene (a table and a post between start and goal)
def box(oid, size, pos):
    return {
        "id": oid,
        "header": {"frame_id": "world"},
        "primitives": [{"type": 1, "dimensions": size}],
        "primitive_poses": [{"position": pos, "orientation": [0, 0, 0, 1]}],
    }


scene = {
    "name": "ur5 table",
    "world": {
        "collision_objects": [
            box("table", [0.8, 1.2, 0.04], [0.55, 0.0, -0.06]),
            box("post", [0.08, 0.08, 0.7], [0.36, 0.42, 0.31]),
        ]
    },
}

folder = Path(tempfile.mkdtemp())
(folder / "scene.yaml").write_text(json.dumps(scene))  # JSON is YAML too

start = [0.0, -1.9, 1.9, -1.6, -1.57, 0.0]
goal = [1.4, -1.2, 1.5, -1.9, -1.57, 0.3]
task = task_from_dict(
    {
        "robot": robot,
        "scene": "scene.yaml",
        "grasp": {
            "link": "tool0",
            "object": {"cylinder": {"radius": RADIUS, "length": LENGTH}},
            "sensing": {"frame": "tool0", "features": features},
        },
        "start": start,
        "goal": goal,
        # the URDF's +-2 pi joints would let paths wind round several times
        "joint_limits": {name: [-np.pi, np.pi] for name in ("shoulder_pan_joint", "wrist_3_joint")},
    },
    base_dir=folder,
)
grasp = prepare_grasp(task.grasp, "swept")  # guaranteed bounds -> margins -> swept hull
print(
    f"can pose in tool0 [mm]: {np.round(grasp.bounds.nominal.position * 1000, 2)}, "
    f"scalar padding equivalent {grasp.margins.padding.padding_m * 1000:.2f} mm "
    f"(free directions only turning the can onto itself: {grasp.margins.symmetric_free})"
)
checker = SafetyChecker(task.robot, task.scene, grasp.attached)

# --- your own OMPL set-up, with safeplan's checks installed
n = task.robot.dof
space = ob.RealVectorStateSpace(n)
lims = ob.RealVectorBounds(n)
for i in range(n):
    lims.setLow(i, float(task.robot.lower[i]))
    lims.setHigh(i, float(task.robot.upper[i]))
space.setBounds(lims)
ss = og.SimpleSetup(space)
checker.install(ss)
s, g = space.allocState(), space.allocState()
for i in range(n):
    s[i], g[i] = float(task.start[i]), float(task.goal[i])
ss.setStartAndGoalStates(s, g)
ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
ou.setLogLevel(ou.LOG_NONE)  # (OMPL notes that re-seeding after first use may not repeat)
ou.RNG.setSeed(7)
ou.setLogLevel(ou.LOG_WARN)
if not ss.solve(20.0):
    raise SystemExit("no path found")
ss.simplifySolution(1.0)
path = np.array([st[0:n] for st in ss.getSolutionPath().getStates()])
cert = checker.certify_path(path)
clear = checker.path_clearance(path)
print(
    f"UR5 path: {len(path)} waypoints, certified for every pose the touches allow: "
    f"{cert.valid}; clearance at least {clear.lower_m * 1000:.1f} mm"
)
if not cert.valid:
    raise SystemExit(cert.message)
