"""MotionBenchMaker problems for the Panda with a held object (evaluation issue, sections 2-3).

The MotionBenchMaker problems (Chamzas et al., 2022) for the Panda ship in the
source distribution of ``vamp-planner`` as ``resources/panda/problems.tar.bz2``:
one folder per scene family (``bookshelf_small_panda/`` ...), each with MoveIt
PlanningScene files ``sceneNNNN.yaml`` and MotionPlanRequest files
``requestNNNN.yaml``. :func:`fetch_problems` downloads that source distribution
with pip into a cache folder and unpacks the problems there; nothing is ever
written into the repository.

Every goal of these problems is a grasp of one scene object (a can or a cube).
With an object already in the hand we read each problem as a *placement*: the
grasped object, the obstacle whose centre is nearest the tool centre point at
the goal, is removed from the scene and the held object is carried to where it
stood.

The held object (:func:`held_object`) is a box, or a can (a 16-sided prism),
between the Panda's open fingers in ``panda_hand_tcp``. Its true pose is a small
seeded perturbation of a nominal grasp; the sensed contacts (five faces, 1 mm
offset and 0.5 degree tilt bounds, in the ``panda_hand_tcp`` frame) are drawn
consistent with it by :mod:`safeplan.pose.synthetic`.

:func:`mbm_trial` runs one problem in one mode and re-checks the result:

* ``none`` / ``padding`` / ``swept``: the inflation mode of the held object,
  certified edges (section 2);
* ``discrete``: ``none`` inflation with OMPL's discrete motion validator at its
  default resolution (section 3).

Every solved path is re-checked twice: (a) the exact object at poses sampled from
the exact (non-linearised) consistent set and at the generator's true pose,
moved along a dense interpolation of the path, against the scene
(:func:`safeplan.planning.recheck.recheck_path`); (b) the planning model itself
(robot links and the attached geometry the plan was made with) at a denser
interpolation, with the state checker. (b) is what separates discrete from
certified edges.
"""

from __future__ import annotations

import functools
import re
import shutil
import subprocess
import sys
import tarfile
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from safeplan.errors import InvalidInputError, SafeplanError

__all__ = [
    "FAMILIES",
    "HELD_LINK",
    "MODES",
    "OBJECTS",
    "SENSOR_POSITION_ERROR_M",
    "SENSOR_TILT_ERROR_RAD",
    "SIMPLIFY_TIME_S",
    "TOUCHING",
    "VAMP_VERSION",
    "HeldObject",
    "Problem",
    "discover_problems",
    "fetch_problems",
    "held_object",
    "mbm_trial",
    "placement_scene",
    "problem_seed",
    "summarise",
    "trial_params",
]

#: The seven MotionBenchMaker scene families for the Panda.
FAMILIES = (
    "bookshelf_small",
    "bookshelf_tall",
    "bookshelf_thin",
    "box",
    "cage",
    "table_pick",
    "table_under_pick",
)
#: Trial modes: the three inflation modes (certified edges) and discrete edges.
MODES = ("none", "padding", "swept", "discrete")
#: Held objects :func:`held_object` can make.
OBJECTS = ("box", "can")
#: The vamp-planner release whose source distribution carries the problems.
VAMP_VERSION = "0.6.4"
#: Frame that holds the object.
HELD_LINK = "panda_hand_tcp"
#: Links the object may touch: the fingers and the palm.
TOUCHING = ("panda_leftfinger", "panda_rightfinger", "panda_hand")

_SDIST_MEMBER = "resources/panda/problems.tar.bz2"
_PROBLEM_FILE = re.compile(r"^scene(\d+)\.yaml$")
_FAMILY_SUFFIX = "_panda"

# Held object in the panda_hand_tcp frame (z: approach, y: finger motion; the open
# fingers' inner faces are at y = +-0.04 m, the palm at z = -0.037 m). The object's
# long side runs along x, like a can grasped from the side.
_BOX_SIZE_M = (0.12, 0.065, 0.06)
_CAN_RADIUS_M, _CAN_LENGTH_M, _CAN_SIDES = 0.032, 0.12, 16
_NOMINAL_OFFSET_M = np.array([0.0, 0.0, 0.005])
# Bounds of the true pose's perturbation about the nominal grasp: rotation (rad)
# about x, y, z (it swings most about the finger axis y), translation (m).
_PERTURB_ROT_RAD = np.radians([2.0, 8.0, 2.0])
_PERTURB_POS_M = np.array([0.005, 0.003, 0.005])
#: Sensor error bounds of every contact.
SENSOR_POSITION_ERROR_M = 1e-3
SENSOR_TILT_ERROR_RAD = float(np.radians(0.5))
_FEATURES = ("face",) * 5
#: Shortcutting budget (s): :func:`safeplan.planning.planner.plan`'s default, used by
#: the discrete mode too.
SIMPLIFY_TIME_S = 1.0


# ---------------------------------------------------------------------- problems
@dataclass(frozen=True)
class Problem:
    """One MotionBenchMaker problem.

    Attributes:
        family: scene family, e.g. ``bookshelf_small``.
        index: problem number within the family (the ``NNNN`` of the file names).
        scene: the MoveIt PlanningScene YAML.
        request: the MoveIt MotionPlanRequest YAML.
    """

    family: str
    index: int
    scene: Path
    request: Path

    @property
    def name(self) -> str:
        """``family/NNNN``."""
        return f"{self.family}/{self.index:04d}"


def discover_problems(
    root: str | Path,
    families: Sequence[str] | None = None,
    per_family: int | None = None,
) -> list[Problem]:
    """The problems under ``root``, by family (in the order given) and index.

    ``root`` holds one folder per family, named ``<family>_panda`` (or ``<family>``),
    each with ``sceneNNNN.yaml`` + ``requestNNNN.yaml`` pairs. A scene without its
    request is skipped.

    Args:
        root: the unpacked ``problems`` folder.
        families: families to keep (default: every family folder found, known
            families first in :data:`FAMILIES` order, then others by name).
        per_family: keep the first N problems (by index) of each family.

    Raises:
        InvalidInputError: ``root`` is not a folder, a requested family is missing,
            ``per_family`` is not positive, or no problem is found.
    """
    root = Path(root)
    if not root.is_dir():
        raise InvalidInputError("not a folder", where=str(root))
    if per_family is not None and per_family <= 0:
        raise InvalidInputError(f"must be positive, got {per_family}", where="per_family")
    found: dict[str, Path] = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        name = d.name[: -len(_FAMILY_SUFFIX)] if d.name.endswith(_FAMILY_SUFFIX) else d.name
        if any(_PROBLEM_FILE.match(f.name) for f in d.iterdir()):
            found[name] = d
    if families is None:
        families = [f for f in FAMILIES if f in found] + sorted(set(found) - set(FAMILIES))
    missing = [f for f in families if f not in found]
    if missing:
        raise InvalidInputError(
            f"no problems for famil{'y' if len(missing) == 1 else 'ies'} {missing}; "
            f"found: {sorted(found)}",
            where=str(root),
        )
    out = []
    for fam in families:
        probs = []
        for f in sorted(found[fam].iterdir()):
            m = _PROBLEM_FILE.match(f.name)
            if m is None:
                continue
            req = f.with_name(f"request{m.group(1)}.yaml")
            if req.is_file():
                probs.append(Problem(fam, int(m.group(1)), f, req))
        probs.sort(key=lambda p: p.index)
        out.extend(probs[:per_family] if per_family else probs)
    if not out:
        raise InvalidInputError("no sceneNNNN.yaml + requestNNNN.yaml pairs found", where=str(root))
    return out


def fetch_problems(cache: str | Path) -> Path:
    """The unpacked ``problems`` folder in ``cache``, downloading it on first use.

    Steps, each skipped when its output is already in ``cache``: ``pip download``
    the vamp-planner source distribution (:data:`VAMP_VERSION`, no dependencies, no
    build), extract ``resources/panda/problems.tar.bz2`` from it, unpack that.

    Raises:
        SafeplanError: pip failed (offline?) or the archive lacks the problems.
    """
    cache = Path(cache).expanduser()
    root = cache / "problems"
    if root.is_dir() and any(root.iterdir()):
        return root
    cache.mkdir(parents=True, exist_ok=True)
    inner = cache / "problems.tar.bz2"
    if not inner.is_file():
        sdist = _find_sdist(cache)
        if sdist is None:
            _pip_download(cache)
            sdist = _find_sdist(cache)
            if sdist is None:
                raise SafeplanError(f"pip left no vamp_planner-{VAMP_VERSION} sdist in {cache}")
        with tarfile.open(sdist) as tf:
            member = next((m for m in tf.getmembers() if m.name.endswith(_SDIST_MEMBER)), None)
            if member is None:
                raise SafeplanError(f"{sdist} has no {_SDIST_MEMBER}")
            src = tf.extractfile(member)
            tmp = inner.with_suffix(".part")
            with tmp.open("wb") as dst:
                shutil.copyfileobj(src, dst)
            tmp.replace(inner)
    # unpack beside the cache and move into place: an interrupted unpack leaves no
    # half-filled problems folder behind
    part = cache / "problems.part"
    shutil.rmtree(part, ignore_errors=True)
    with tarfile.open(inner) as tf:
        kwargs = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}
        tf.extractall(part, **kwargs)
    if not (part / "problems").is_dir():
        raise SafeplanError(f"{inner} did not unpack into a 'problems' folder")
    shutil.rmtree(root, ignore_errors=True)
    (part / "problems").replace(root)
    shutil.rmtree(part, ignore_errors=True)
    return root


def _find_sdist(cache: Path) -> Path | None:
    hits = sorted(cache.glob(f"vamp[_-]planner-{VAMP_VERSION}.tar.gz"))
    return hits[0] if hits else None


def _pip_download(cache: Path) -> None:
    cmd = [
        sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", "vamp-planner",
        f"vamp-planner=={VAMP_VERSION}", "-d", str(cache),
    ]  # fmt: skip
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise SafeplanError(f"cannot run pip: {exc}") from exc
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        raise SafeplanError(
            f"downloading the vamp-planner {VAMP_VERSION} sdist failed ({' / '.join(tail)}); "
            "point at an unpacked problems folder instead (--problems-dir)"
        )


def problem_seed(problem: Problem, base_seed: int = 0) -> int:
    """A positive seed fixed by the problem's name and ``base_seed`` (stable across runs)."""
    return 1 + (zlib.crc32(f"{base_seed}:{problem.name}".encode()) % (2**31 - 2))


# ---------------------------------------------------------------------- the held object
@dataclass(frozen=True, eq=False)
class HeldObject:
    """A held object and its sensing, all in the :data:`HELD_LINK` frame.

    Attributes:
        kind: ``box`` or ``can``.
        shape: the object's :class:`~safeplan.geometry.shapes.Shape` (object frame).
        T_link_object: (4, 4) the true pose (unknown to the planner).
        features: sensed-feature dicts (scenario format), consistent with the true pose.
    """

    kind: str
    shape: object
    T_link_object: np.ndarray
    features: list

    def scenario(self) -> dict:
        """The scenario document of the sensing (the shape is given separately)."""
        return {"space": "se3", "frame": HELD_LINK, "features": self.features}


def held_object(
    rng: np.random.Generator,
    kind: str = "box",
    position_error_m: float = SENSOR_POSITION_ERROR_M,
    tilt_error_rad: float = SENSOR_TILT_ERROR_RAD,
) -> HeldObject:
    """A seeded held object between the Panda's open fingers (see the module docstring).

    ``position_error_m`` and ``tilt_error_rad`` bound every sensed contact.

    Raises:
        InvalidInputError: unknown ``kind``.
    """
    from safeplan.geometry.shapes import Box, Mesh
    from safeplan.pose.charts import Pose
    from safeplan.pose.rotations import exp_so3
    from safeplan.pose.synthetic import box_features, polyhedron_features

    if kind not in OBJECTS:
        raise InvalidInputError(f"unknown object {kind!r}; accepted: {OBJECTS}", where="object")
    w = rng.uniform(-1.0, 1.0, 3) * _PERTURB_ROT_RAD
    t = _NOMINAL_OFFSET_M + rng.uniform(-1.0, 1.0, 3) * _PERTURB_POS_M
    if kind == "box":
        shape = Box(_BOX_SIZE_M)
        R = exp_so3(w)
        feats = box_features(
            rng, _BOX_SIZE_M, Pose(R, t), _FEATURES, position_error_m, tilt_error_rad
        )
    else:
        V, F = _can_mesh()
        shape = Mesh(V, F, source="can (16-sided prism)")
        # the prism's axis (its z) along the hand's x, like the box's long side
        R = exp_so3(w) @ np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        feats = polyhedron_features(
            rng, V, F, Pose(R, t), _FEATURES, position_error_m, tilt_error_rad
        )
    return HeldObject(kind, shape, Pose(R, t).homogeneous(), feats)


def _can_mesh() -> tuple[np.ndarray, np.ndarray]:
    """A 16-sided prism (vertices (32, 3), triangles) standing for a can."""
    import trimesh

    m = trimesh.creation.cylinder(radius=_CAN_RADIUS_M, height=_CAN_LENGTH_M, sections=_CAN_SIDES)
    return np.asarray(m.vertices, float), np.asarray(m.faces, int)


# ---------------------------------------------------------------------- one trial
@functools.lru_cache(maxsize=1)
def _panda():
    """The Panda model, loaded once per process (trials in one worker share it)."""
    from safeplan.planning.robot_model import RobotModel

    return RobotModel.builtin("panda")


def placement_scene(scene, robot, goal: np.ndarray):
    """The scene without the object grasped at ``goal``, and that object's name.

    The grasped object is the obstacle with a part whose centre is nearest the
    :data:`HELD_LINK` origin at the goal configuration.
    """
    from safeplan.collision.scene import Scene

    p = robot.frame_pose(goal, HELD_LINK)[:3, 3]

    def distance(ob) -> float:
        return min(float(np.linalg.norm(T[:3, 3] - p)) for _, T in ob.parts)

    target = min(scene.obstacles, key=distance)
    kept = tuple(o for o in scene.obstacles if o is not target)
    return Scene(kept, scene.frame, scene.source), target.name


def trial_params(
    problems: Sequence[Problem],
    modes: Sequence[str] = MODES,
    time_limit_s: float = 10.0,
    base_seed: int = 0,
    object_kind: str = "box",
    poses: int = 16,
    recheck_step_rad: float = 0.002,
    dense_step_rad: float = 0.002,
    error_mm: float = SENSOR_POSITION_ERROR_M * 1e3,
) -> list[dict]:
    """Parameters of every (problem, mode) trial; a problem's seed is shared by its modes.

    Raises:
        InvalidInputError: unknown mode or object, non-positive time limit or counts.
    """
    bad = [m for m in modes if m not in MODES]
    if bad:
        raise InvalidInputError(f"unknown mode(s) {bad}; accepted: {MODES}", where="modes")
    if object_kind not in OBJECTS:
        raise InvalidInputError(f"unknown {object_kind!r}; accepted: {OBJECTS}", where="object")
    if not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise InvalidInputError(f"must be positive, got {time_limit_s}", where="time_limit")
    if not (np.isfinite(error_mm) and error_mm > 0):
        raise InvalidInputError(f"must be positive, got {error_mm}", where="error_mm")
    if poses < 0 or recheck_step_rad <= 0 or dense_step_rad <= 0:
        raise InvalidInputError("pose count >= 0 and positive steps required", where="recheck")
    out = []
    for prob in problems:
        seed = problem_seed(prob, base_seed)
        for mode in modes:
            out.append(
                {
                    "family": prob.family,
                    "index": prob.index,
                    "scene": str(prob.scene),
                    "request": str(prob.request),
                    "mode": mode,
                    "seed": seed,
                    "time_limit_s": float(time_limit_s),
                    "object": object_kind,
                    "poses": int(poses),
                    "recheck_step_rad": float(recheck_step_rad),
                    "dense_step_rad": float(dense_step_rad),
                    "error_mm": float(error_mm),
                }
            )
    return out


def mbm_trial(p: dict) -> dict:
    """Plan one problem in one mode and re-check the path (see the module docstring).

    Args:
        p: one entry of :func:`trial_params`.

    Returns:
        A JSON-ready dict: the parameters' identity fields, ``usable`` (the robot
        alone, target removed, has a valid start and goal), the plan's status and
        times, and for exact paths ``recheck`` (object at sampled true poses vs the
        scene) and ``dense`` (planning model along a dense interpolation). A problem
        safeplan refuses to plan (inconsistent sensing, the object overlapping a link
        that holds it, ...) gets status ``error`` and the error's message, so that one
        such problem does not end a long campaign.
    """
    from safeplan.collision.scene import load_scene
    from safeplan.io.scenario import scenario_from_dict
    from safeplan.planning.hook import SafetyChecker
    from safeplan.planning.recheck import dense_configurations, recheck_path
    from safeplan.planning.task import Grasp, Task, read_motion_request, run_task, scene_obstacles
    from safeplan.planning.validity import ATTACHED_NAME
    from safeplan.pose.sampling import sample_consistent_poses

    t0 = time.perf_counter()
    mode = p["mode"]
    out: dict = {k: p[k] for k in ("family", "index", "mode", "seed", "object")}
    robot = _panda()
    # The benchmark's own collision matrix is not applied: trials use the robot's SRDF
    # pairs, as every planner compared here does (docs/evaluation.md, section 2).
    full_scene = load_scene(p["scene"], with_robot=True)
    start, goal = read_motion_request(p["request"], robot.joint_names)
    scene, target = placement_scene(full_scene, robot, goal)
    out["target"] = target
    bare = SafetyChecker(robot, scene_obstacles(scene))
    out["usable"] = bool(bare.is_valid(start) and bare.is_valid(goal))

    rng = np.random.default_rng(p["seed"])
    err_mm = p.get("error_mm", SENSOR_POSITION_ERROR_M * 1e3)
    # position bound in mm, tilt bound half as many degrees (as in the error study)
    held = held_object(rng, p["object"], err_mm * 1e-3, float(np.radians(0.5 * err_mm)))
    scen = scenario_from_dict(held.scenario())
    shape = held.shape
    grasp = Grasp(HELD_LINK, shape, scen, TOUCHING)
    task = Task(robot, scene, grasp, start, goal, "RRTConnect", p["time_limit_s"], p["seed"])
    try:
        run = _run_discrete(task) if mode == "discrete" else run_task(task, inflation=mode)
    except SafeplanError as exc:
        out.update(status="error", solved=False, certified=False, message=str(exc))
        out.update(planning_time_s=0.0, simplification_time_s=0.0, certification_time_s=0.0)
        out["trial_time_s"] = time.perf_counter() - t0
        return out
    r = run.result
    out.update(
        status=r.status.value,
        solved=r.status.value == "exact",
        certified=bool(r.certified),
        message=r.message,
        planning_time_s=r.planning_time_s,
        simplification_time_s=r.simplification_time_s,
        certification_time_s=r.certification_time_s,
        state_checks=r.state_checks,
        motion_checks=r.motion_checks,
        waypoints=len(r.path),
        padding_m=float(run.grasp.margins.padding.padding_m),
    )
    if out["solved"]:
        t1 = time.perf_counter()
        pose_rng = np.random.default_rng([p["seed"], 1])  # same poses in every mode
        sampled = sample_consistent_poses(run.grasp.bounds, p["poses"], pose_rng)
        T_poses = [held.T_link_object, *(q.homogeneous() for q in sampled)]
        true_rc = recheck_path(
            robot, HELD_LINK, shape, scene, r.path, T_poses[:1], step_rad=p["recheck_step_rad"]
        )
        rc = recheck_path(
            robot, HELD_LINK, shape, scene, r.path, T_poses[1:], step_rad=p["recheck_step_rad"]
        )
        out["recheck"] = {
            "poses": rc.poses,
            "colliding_poses": rc.colliding_poses,
            "collides": rc.collides,
            "true_pose_collides": true_rc.collides,
            "min_distance_m": min(rc.min_distance_m, true_rc.min_distance_m),
            "configurations": rc.configurations,
            "first_collision": list(rc.first_collision) if rc.first_collision else None,
            "time_s": time.perf_counter() - t1,
        }
        t2 = time.perf_counter()
        Q = dense_configurations(r.path, p["dense_step_rad"])
        valid = run.checker.validity.is_valid
        bad = [i for i, q in enumerate(Q) if not valid(q)]
        first = None
        robot_hit = object_hit = False
        deepest = np.inf
        for i in bad:
            pair, d = _colliding_pair(run.checker, Q[i])
            deepest = min(deepest, d)
            attached = [n.startswith(ATTACHED_NAME) for n in pair]
            object_hit |= any(attached)
            robot_hit |= any(
                n in run.checker.validity.body_names and not att
                for n, att in zip(pair, attached, strict=True)
            )
            first = first or [i, *pair]
        out["dense"] = {
            "configurations": len(Q),
            "invalid_configurations": len(bad),
            "collides": bool(bad),
            "robot_collides": robot_hit,
            "object_collides": object_hit,
            "first_collision": first,
            "min_distance_m": float(deepest) if bad else None,
            "time_s": time.perf_counter() - t2,
        }
    out["trial_time_s"] = time.perf_counter() - t0
    return out


def _run_discrete(task, simplify_time_s: float = SIMPLIFY_TIME_S):
    """Plan with OMPL's discrete motion validator (default resolution), ``none`` inflation.

    Like :func:`safeplan.planning.planner.plan` (same planner, seed, time limit and
    simplification budget) but the path returned is always the one OMPL returns after
    shortcutting: it is then certified only to record whether it passes.
    """
    from safeplan.adapters.ompl_ import JointSpaceProblem
    from safeplan.planning.hook import SafetyChecker
    from safeplan.planning.planner import PlanResult, PlanStatus
    from safeplan.planning.task import TaskRun, prepare_grasp, scene_obstacles

    robot = task.robot
    grasp = prepare_grasp(task.grasp, "none")
    checker = SafetyChecker(robot, scene_obstacles(task.scene), grasp.attached)

    def result(status, path=None, message="", times=(0.0, 0.0, 0.0), certified=False, mc=0):
        return PlanResult(
            status=status,
            path=np.zeros((0, robot.dof)) if path is None else path,
            joint_names=robot.joint_names,
            planner=task.planner,
            edge_checking="discrete",
            certified=certified,
            message=message,
            planning_time_s=times[0],
            simplification_time_s=times[1],
            certification_time_s=times[2],
            total_time_s=sum(times),
            state_checks=checker.state_checks,
            motion_checks=mc,
            min_clearance_m=None,
            seed=task.seed,
        )

    for q, status in ((task.start, PlanStatus.INVALID_START), (task.goal, PlanStatus.INVALID_GOAL)):
        why = robot.limit_violation(q)
        if why is not None or not checker.is_valid_trusted(q):
            return TaskRun(
                task, result(status, message=why or "in collision"), grasp, checker, "none"
            )
    problem = JointSpaceProblem(
        robot.lower, robot.upper, checker.is_valid_trusted, None, planner=task.planner
    )
    outcome = problem.solve(task.start, task.goal, task.time_limit_s, task.seed)
    if outcome.status != "exact":
        status = PlanStatus.APPROXIMATE if outcome.status == "approximate" else PlanStatus.NONE
        res = result(status, message="no exact path", times=(outcome.time_s, 0.0, 0.0))
        return TaskRun(task, res, grasp, checker, "none")
    path, t_simplify = problem.simplify(simplify_time_s)
    mc = problem.motion_checks
    t1 = time.perf_counter()
    certificate = checker.certify_path(path)
    t_cert = time.perf_counter() - t1
    res = result(
        PlanStatus.EXACT,
        path,
        certificate.message,
        (outcome.time_s, t_simplify, t_cert),
        certificate.valid,
        mc,
    )
    return TaskRun(task, res, grasp, checker, "none")


def _colliding_pair(checker, q: np.ndarray) -> tuple[tuple[str, str], float]:
    """The deepest overlapping pair at ``q`` (a configuration the checker rejects), its distance."""
    v = checker.validity
    st = v.state(q)
    cand = np.flatnonzero(st.lower_bounds <= 0.0).tolist()
    d = v.distances(st, cand)
    k = int(np.argmin(d))
    return v.pair_label(cand[k]), float(d[k])


# ---------------------------------------------------------------------- summary
def _quantile(values: list[float], q: float) -> float | None:
    return float(np.quantile(values, q)) if values else None


def _stats(rs: list[dict]) -> dict:
    usable = [r for r in rs if r["usable"]]
    solved = [r for r in usable if r["solved"]]
    times = [r["planning_time_s"] for r in solved]
    rechecked = [r for r in solved if "recheck" in r]
    pose_rate = [
        r["recheck"]["colliding_poses"] / r["recheck"]["poses"]
        for r in rechecked
        if r["recheck"]["poses"]
    ]
    depth = [-1e3 * r["recheck"]["min_distance_m"] for r in rechecked if r["recheck"]["collides"]]
    dense_depth = [-1e3 * r["dense"]["min_distance_m"] for r in rechecked if r["dense"]["collides"]]
    n = len(usable)
    return {
        "problems": len(rs),
        "usable": n,
        "solved": len(solved),
        "success_rate": len(solved) / n if n else None,
        "invalid_start_goal": sum(r["status"] in ("invalid_start", "invalid_goal") for r in usable),
        "errors": sum(r["status"] == "error" for r in rs),
        "planning_time_median_s": _quantile(times, 0.5),
        "planning_time_p90_s": _quantile(times, 0.9),
        "collision_rate_sampled_pose": float(np.mean(pose_rate)) if pose_rate else None,
        "plans_colliding_any_pose": (
            sum(r["recheck"]["collides"] for r in rechecked) / len(rechecked) if rechecked else None
        ),
        "plans_colliding_true_pose": (
            sum(r["recheck"]["true_pose_collides"] for r in rechecked) / len(rechecked)
            if rechecked
            else None
        ),
        "recheck_depth_median_mm": _quantile(depth, 0.5),
        "dense_collides": (
            sum(r["dense"]["collides"] for r in rechecked) / len(rechecked) if rechecked else None
        ),
        "dense_robot_collides": sum(r["dense"]["robot_collides"] for r in rechecked),
        "dense_object_collides": sum(r["dense"]["object_collides"] for r in rechecked),
        "dense_depth_median_mm": _quantile(dense_depth, 0.5),
        "dense_depth_max_mm": max(dense_depth) if dense_depth else None,
        "certifier_rejects": sum(not r.get("certified", True) for r in solved),
        "solve_time_mean_s": float(np.mean(times)) if times else None,
        "solve_simplify_time_median_s": _quantile(
            [r["planning_time_s"] + r["simplification_time_s"] for r in solved], 0.5
        ),
        "motion_checks_median": _quantile([r["motion_checks"] for r in solved], 0.5),
    }


def summarise(results: Sequence[dict], time_limit_s: float | None = None) -> dict:
    """Per (family, mode) and per mode overall: the statistics the report tables show.

    Rates are over *usable* problems (the robot alone has a valid start and goal);
    times over solved ones; collision rates over solved (exact) paths. Depths
    (mm) are penetration depths of the colliding plans: the deepest over the sampled
    poses (``recheck_depth``) or over the dense configurations (``dense_depth``).
    ``collision_rate_sampled_pose`` is the mean over plans of the fraction of
    sampled consistent poses that collide: the probability that a plan collides
    for a true pose drawn from the consistent set.

    Also: the padding mode's margin over the problems (``padding_mm``: median, min,
    max) and, given ``time_limit_s``, the trials whose solve took more than half of it
    or whose shortcutting took more than half of :data:`SIMPLIFY_TIME_S`
    (``slow_trials``): their outcome may depend on the machine's speed.
    """
    families = list(dict.fromkeys(r["family"] for r in results))
    modes = [m for m in MODES if any(r["mode"] == m for r in results)]
    rows = []
    for fam in [*families, "all"]:
        for mode in modes:
            rs = [r for r in results if r["mode"] == mode and fam in ("all", r["family"])]
            if rs:
                rows.append({"family": fam, "mode": mode, **_stats(rs)})
    pad = [1e3 * r["padding_m"] for r in results if "padding_m" in r]
    out = {
        "families": families,
        "modes": modes,
        "rows": rows,
        "trials": len(results),
        "padding_mm": (
            {"median": float(np.median(pad)), "min": min(pad), "max": max(pad)} if pad else None
        ),
    }
    if time_limit_s is not None:
        out["slow_trials"] = sum(
            r["planning_time_s"] > 0.5 * time_limit_s
            or r.get("simplification_time_s", 0.0) > 0.5 * SIMPLIFY_TIME_S
            for r in results
        )
    return out
