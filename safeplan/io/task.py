"""Task files: robot + scene + grasped object with sensed contacts + start/goal.

This module reads and validates the file (and a MoveIt MotionPlanRequest giving the
start and goal); :func:`safeplan.pipeline.run_task` runs the stages on the result.

Format (YAML or JSON; paths relative to the task file)::

    robot: {urdf: robots/arm6/arm6.urdf, srdf: robots/arm6/arm6.srdf}   # or {builtin: arm6}
    scene: scene.yaml             # safeplan scene or MoveIt PlanningScene YAML (optional)
    grasp: {link: tool0, object: {box: {size: [0.12, 0.08, 0.05]}},
            sensing: contacts.json, touching: [finger_left, finger_right]}
    start: [0, 0, 0, 0, 0, 0]     # or request: request.yaml (MoveIt MotionPlanRequest)
    goal: [1.2, -0.4, 0.6, 0, 0.5, 0]
    planner: RRTConnect
    time_limit: 10
    seed: 1
    inflation: swept

Numbers are read by :mod:`safeplan.io.values`, as in every other format: joint values
(here and in a MotionPlanRequest) are numbers within ``TOL.max_joint_value``,
``time_limit`` is positive and at most ``TOL.max_time_limit_s``, ``seed`` an integer in
``1 .. TOL.max_seed`` (docs/formats.md, "Numbers and limits").
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from safeplan.errors import InvalidInputError
from safeplan.io.files import read_document
from safeplan.io.values import (
    COORDINATE,
    JOINT_VALUE,
    TIME_LIMIT,
    Quantity,
    check_keys,
    describe,
    read_integer,
    read_mapping,
    read_number,
    read_vector,
    short_repr,
)
from safeplan.tolerances import TOL

if TYPE_CHECKING:
    from safeplan.collision.scene import Scene
    from safeplan.geometry.shapes import Shape
    from safeplan.io.scenario import Scenario
    from safeplan.planning.robot_model import RobotModel

__all__ = [
    "Grasp",
    "MotionRequest",
    "Task",
    "load_motion_request",
    "load_task",
    "read_motion_request",
    "task_from_dict",
]

_TASK_FIELDS = (
    "robot", "scene", "grasp", "start", "goal", "request", "planner", "time_limit",
    "seed", "inflation", "name", "description", "simplify", "method", "joint_limits",
)  # fmt: skip
_GRASP_FIELDS = ("link", "object", "sensing", "touching")


@dataclass(frozen=True, eq=False)
class Grasp:
    """An object held by a link, known from sensing in that link's frame.

    Attributes:
        link: the holding frame.
        shape: the object's shape (object frame).
        scenario: the sensing scenario; its features are in the link frame.
        touching: links allowed to touch the object.
    """

    link: str
    shape: Shape
    scenario: Scenario
    touching: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Task:
    """A validated planning task.

    Attributes:
        robot: the :class:`~safeplan.planning.RobotModel`.
        scene: the :class:`~safeplan.collision.Scene` or None.
        grasp: the held object or None.
        start: (dof,) start configuration.
        goal: (dof,) goal configuration.
        planner: OMPL planner name.
        time_limit_s: planning time limit.
        seed: OMPL seed or None.
        inflation: ``none``, ``padding`` or ``swept``.
        simplify: simplify (and re-certify) the path.
        source: file the task came from.
        method: pose-bound method of the held object (``"rigorous"`` or ``"first_order"``;
            None: the sensing scenario's).
    """

    robot: RobotModel
    scene: Scene | None
    grasp: Grasp | None
    start: np.ndarray
    goal: np.ndarray
    planner: str = "RRTConnect"
    time_limit_s: float = 10.0
    seed: int | None = 1
    inflation: str = "swept"
    simplify: bool = True
    source: str = ""
    method: str | None = None


# ---------------------------------------------------------------------- loading
def _resolve(base: Path, value, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise InvalidInputError("expected a file path", where=where)
    p = Path(value)
    return p if p.is_absolute() else base / p


def _joint_limits(spec: Any) -> dict[str, np.ndarray]:
    """``joint_limits: {name: [lower, upper]}`` (checked against the robot by the caller)."""
    read_mapping(spec, 'field "joint_limits"', "joint_limits", "of joint names to [lower, upper]")
    out = {}
    for name, value in spec.items():
        if not isinstance(name, str):
            raise InvalidInputError(
                f"expected a joint name, got {describe(name)}", 'field "joint_limits"'
            )
        where = f'field "joint_limits.{name}"'
        out[name] = read_vector(value, 2, where, JOINT_VALUE, what="[lower, upper]")
    return out


def _robot(spec, base: Path):
    from safeplan.planning import RobotModel

    if not isinstance(spec, Mapping):
        raise InvalidInputError(
            "expected {builtin: NAME} or {urdf: ..., srdf: ...}", where='field "robot"'
        )
    check_keys(spec, ("builtin", "urdf", "srdf", "package_dirs"), 'field "robot"')
    if "builtin" in spec:
        name = spec["builtin"]
        if not isinstance(name, str):
            raise InvalidInputError(
                f"expected a robot name, got {describe(name)}", where='field "robot.builtin"'
            )
        return RobotModel.builtin(name)
    if "urdf" not in spec:
        raise InvalidInputError("needs 'builtin' or 'urdf'", where='field "robot"')
    urdf = _resolve(base, spec["urdf"], 'field "robot.urdf"')
    srdf = _resolve(base, spec["srdf"], 'field "robot.srdf"') if spec.get("srdf") else None
    dirs = spec.get("package_dirs", [])
    if not isinstance(dirs, list):
        raise InvalidInputError(
            f"expected a list of folders, got {describe(dirs)}", where='field "robot.package_dirs"'
        )
    dirs = [_resolve(base, d, 'field "robot.package_dirs"') for d in dirs]
    return RobotModel.from_urdf(urdf, srdf, package_dirs=dirs)


_REQUEST_FIELDS = (
    "workspace_parameters", "start_state", "goal_constraints", "path_constraints",
    "trajectory_constraints", "reference_trajectories", "pipeline_id", "planner_id",
    "group_name", "num_planning_attempts", "allowed_planning_time",
    "max_velocity_scaling_factor", "max_acceleration_scaling_factor",
    "cartesian_speed_end_effector_link", "cartesian_speed_limited_link", "max_cartesian_speed",
)  # fmt: skip
_START_FIELDS = ("joint_state", "multi_dof_joint_state", "attached_collision_objects", "is_diff")
_JOINT_STATE_FIELDS = ("header", "name", "position", "velocity", "effort")
_CONSTRAINTS_FIELDS = (
    "name", "joint_constraints", "position_constraints", "orientation_constraints",
    "visibility_constraints",
)  # fmt: skip
_JOINT_CONSTRAINT_FIELDS = (
    "joint_name",
    "position",
    "tolerance_above",
    "tolerance_below",
    "weight",
)
#: a joint constraint's tolerance (rad or m): the exact goal satisfies any of them
JOINT_TOLERANCE = Quantity("a joint tolerance", "joint tolerances", "", 0.0, TOL.max_joint_value)
#: MoveIt's velocity and acceleration scaling factors
_SCALING = Quantity("a scaling factor", "scaling factors", "", 0.0, 1.0)


@dataclass(frozen=True)
class MotionRequest:
    """What safeplan takes from a MoveIt MotionPlanRequest.

    Attributes:
        start: (dof,) start configuration (``start_state.joint_state``).
        goal: (dof,) goal configuration (``goal_constraints[0].joint_constraints``): the
            constraints' positions, which satisfy any tolerances >= 0 they carry.
        allowed_planning_time_s: ``allowed_planning_time`` (None when absent or 0, which
            MoveIt reads as its default).
        planner_id: MoveIt's planner configuration name ("" when absent); not used (the
            task's ``planner`` is OMPL's planner name).
        group_name: the planning group ("" when absent); not used.
    """

    start: np.ndarray
    goal: np.ndarray
    allowed_planning_time_s: float | None = None
    planner_id: str = ""
    group_name: str = ""


def read_motion_request(
    path: str | Path, joint_names: Sequence[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal from a MoveIt MotionPlanRequest YAML, matched by joint name.

    The request is validated as :func:`load_motion_request` does (everything it does not
    use is refused or documented as ignored).

    Raises:
        InvalidInputError: see :func:`load_motion_request`.
    """
    req = load_motion_request(path, joint_names)
    return req.start, req.goal


def load_motion_request(path: str | Path, joint_names: Sequence[str]) -> MotionRequest:
    """Read a MoveIt MotionPlanRequest YAML for a robot with these joints.

    ``start_state.joint_state`` gives the start, ``goal_constraints[0].joint_constraints``
    the goal, both matched by joint name. Start joints the robot model does not have
    (such as the Panda's locked fingers) are ignored; the goal must constrain every
    model joint and no other. Joint tolerances and weights must be numbers >= 0: the
    goal is the constraints' exact positions, inside every tolerance. Fields that do not
    change the geometry (``planner_id``, ``group_name``, ``num_planning_attempts``,
    scaling factors, ``workspace_parameters`` of a fixed-base arm) are checked for type
    and not used; ``allowed_planning_time`` is returned.

    Raises:
        InvalidInputError: unknown fields; missing sections; a joint set twice; a value
            that is not a number within ``TOL.max_joint_value``; a model joint the
            request does not set; several goal constraints; position, orientation,
            visibility, path or trajectory constraints; attached objects in the start
            state; a start state that moves the robot's base; negative tolerances.
    """
    from safeplan.io.moveit import check_multi_dof_state

    path = Path(path)
    doc = read_document(path)
    where = str(path)
    if not isinstance(doc, Mapping):
        raise InvalidInputError("expected a MotionPlanRequest mapping", where=where)

    def at(field: str) -> str:
        return f'{where}: field "{field}"'

    check_keys(doc, _REQUEST_FIELDS, where, "MotionPlanRequest field")
    needs = (
        "needs start_state.joint_state {name, position} and "
        "goal_constraints[0].joint_constraints [{joint_name, position}]"
    )
    start_state = doc.get("start_state")
    if not isinstance(start_state, Mapping) or "joint_state" not in start_state:
        raise InvalidInputError(f"{needs} (missing or malformed: 'start_state')", where=where)
    _only(start_state, _START_FIELDS, at("start_state"))
    if start_state.get("attached_collision_objects"):
        raise InvalidInputError(
            "attached objects in a request's start state are not supported: put them in "
            "the scene's robot_state.attached_collision_objects",
            where=at("start_state.attached_collision_objects"),
        )
    if not isinstance(start_state.get("is_diff", False), bool):
        raise InvalidInputError("must be true or false", where=at("start_state.is_diff"))
    check_multi_dof_state(
        start_state.get("multi_dof_joint_state"), at("start_state.multi_dof_joint_state")
    )
    start = _start_values(start_state["joint_state"], joint_names, where)
    goal = _goal_values(doc.get("goal_constraints"), joint_names, where, needs)
    for field in ("path_constraints", "trajectory_constraints"):
        _no_constraints(doc.get(field), at(field), field)
    refs = doc.get("reference_trajectories")
    if refs:
        raise InvalidInputError(
            "reference trajectories are not supported (safeplan plans from start to goal)",
            where=at("reference_trajectories"),
        )
    for field in ("planner_id", "pipeline_id", "group_name", "cartesian_speed_end_effector_link",
                  "cartesian_speed_limited_link"):  # fmt: skip
        if doc.get(field) is not None and not isinstance(doc[field], str):
            raise InvalidInputError(f"expected a name, got {describe(doc[field])}", at(field))
    if doc.get("num_planning_attempts") is not None:
        read_integer(doc["num_planning_attempts"], at("num_planning_attempts"), 0)
    for field in ("max_velocity_scaling_factor", "max_acceleration_scaling_factor"):
        if doc.get(field) is not None:
            read_number(doc[field], at(field), _SCALING)
    if doc.get("max_cartesian_speed") is not None:
        read_number(doc["max_cartesian_speed"], at("max_cartesian_speed"), JOINT_TOLERANCE)
    _workspace(doc.get("workspace_parameters"), at("workspace_parameters"))
    time_s = None
    if doc.get("allowed_planning_time") is not None:
        t = read_number(
            doc["allowed_planning_time"],
            at("allowed_planning_time"),
            Quantity("a time limit", "time limits", "s", 0.0, TOL.max_time_limit_s),
        )
        time_s = float(t) if t > 0 else None
    return MotionRequest(
        start, goal, time_s, str(doc.get("planner_id") or ""), str(doc.get("group_name") or "")
    )


def _only(value: Mapping, fields: Sequence[str], where: str) -> None:
    check_keys(value, fields, where, "key")


def _named_values(entries, where: str, label: str) -> dict[str, float]:
    values: dict[str, float] = {}
    for name, value, name_field, value_field in entries:
        if not isinstance(name, str):
            raise InvalidInputError(
                f"expected a joint name, got {describe(name)}",
                where=f'{where}: field "{name_field}"',
            )
        if name in values:
            raise InvalidInputError(
                f"joint {name!r} is set twice in {label}", where=f'{where}: field "{name_field}"'
            )
        values[name] = read_number(value, f'{where}: field "{value_field}"', JOINT_VALUE)
    return values


def _start_values(js, joint_names: Sequence[str], where: str) -> np.ndarray:
    field = "start_state.joint_state"
    at = f'{where}: field "{field}"'
    if not isinstance(js, Mapping):
        raise InvalidInputError(f"expected a JointState mapping, got {describe(js)}", where=at)
    _only(js, _JOINT_STATE_FIELDS, at)
    names, positions = js.get("name"), js.get("position")
    if not isinstance(names, list) or not isinstance(positions, list):
        raise InvalidInputError("expected lists 'name' and 'position'", where=at)
    if len(names) != len(positions):
        raise InvalidInputError(f"{len(names)} names but {len(positions)} positions", where=at)
    entries = [
        (n, v, f"{field}.name[{i}]", f"{field}.position[{i}]")
        for i, (n, v) in enumerate(zip(names, positions, strict=True))
    ]
    values = _named_values(entries, where, "start_state")
    missing = [j for j in joint_names if j not in values]
    if missing:
        raise InvalidInputError(f"start_state does not set joint(s) {missing}", where=where)
    return np.array([values[j] for j in joint_names])


def _goal_values(goals, joint_names: Sequence[str], where: str, needs: str) -> np.ndarray:
    if not isinstance(goals, list) or not goals:
        raise InvalidInputError(f"{needs} (missing or malformed: 'goal_constraints')", where=where)
    if len(goals) > 1:
        raise InvalidInputError(
            f"{len(goals)} goal constraints: MoveIt plans to any one of them, safeplan to one "
            "goal configuration; give a single entry",
            where=f'{where}: field "goal_constraints"',
        )
    goal = goals[0]
    at = f'{where}: field "goal_constraints[0]"'
    if not isinstance(goal, Mapping):
        raise InvalidInputError(f"expected a Constraints mapping, got {describe(goal)}", at)
    _only(goal, _CONSTRAINTS_FIELDS, at)
    for kind in ("position_constraints", "orientation_constraints", "visibility_constraints"):
        if goal.get(kind):
            raise InvalidInputError(
                f"{kind} are not supported: safeplan plans to a joint goal (solve the "
                "pose goal for joint values first)",
                where=f'{where}: field "goal_constraints[0].{kind}"',
            )
    field = "goal_constraints[0].joint_constraints"
    jc = goal.get("joint_constraints")
    if not isinstance(jc, list) or not jc:
        raise InvalidInputError(f"{needs} (missing or malformed: 'joint_constraints')", where=where)
    entries = []
    for i, c in enumerate(jc):
        at_i = f'{where}: field "{field}[{i}]"'
        if not isinstance(c, Mapping) or "joint_name" not in c or "position" not in c:
            raise InvalidInputError(
                f"expected {{joint_name, position}}, got {describe(c)}", where=at_i
            )
        _only(c, _JOINT_CONSTRAINT_FIELDS, at_i)
        for key in ("tolerance_above", "tolerance_below", "weight"):
            if c.get(key) is not None:
                read_number(c[key], f'{where}: field "{field}[{i}].{key}"', JOINT_TOLERANCE)
        entries.append((c["joint_name"], c["position"], f"{field}[{i}].joint_name",
                        f"{field}[{i}].position"))  # fmt: skip
    values = _named_values(entries, where, "goal_constraints[0]")
    extra = [j for j in values if j not in joint_names]
    if extra:
        raise InvalidInputError(
            f"goal_constraints[0] constrains joint(s) {extra} the robot model does not have "
            f"(its joints: {', '.join(joint_names)})",
            where=where,
        )
    missing = [j for j in joint_names if j not in values]
    if missing:
        raise InvalidInputError(f"goal_constraints[0] does not set joint(s) {missing}", where=where)
    return np.array([values[j] for j in joint_names])


def _no_constraints(value, where: str, field: str) -> None:
    """``path_constraints`` / ``trajectory_constraints`` must constrain nothing."""
    if value is None:
        return
    if field == "trajectory_constraints":
        read_mapping(value, where, f'field "{field}"')
        _only(value, ("constraints",), where)
        if value.get("constraints"):
            raise InvalidInputError("trajectory constraints are not supported", where)
        return
    if not isinstance(value, Mapping):
        raise InvalidInputError(f"expected a Constraints mapping, got {describe(value)}", where)
    _only(value, _CONSTRAINTS_FIELDS, where)
    used = [k for k in _CONSTRAINTS_FIELDS if k != "name" and value.get(k)]
    if used:
        raise InvalidInputError(
            f"path constraints ({used[0]}) are not supported: safeplan's paths are free "
            "of collisions only",
            where,
        )


def _workspace(value, where: str) -> None:
    """``workspace_parameters`` (bounds of a mobile base): checked, unused for a fixed base."""
    if value is None:
        return
    if not isinstance(value, Mapping):
        raise InvalidInputError(
            f"expected a WorkspaceParameters mapping, got {describe(value)}", where
        )
    _only(value, ("header", "min_corner", "max_corner"), where)
    for key in ("min_corner", "max_corner"):
        corner = value.get(key)
        if corner is None:
            continue
        if isinstance(corner, Mapping):
            _only(corner, ("x", "y", "z"), f'{where[:-1]}.{key}"')
            corner = [corner.get(k, 0.0) for k in ("x", "y", "z")]
        read_vector(corner, 3, f'{where[:-1]}.{key}"', COORDINATE, what="3 numbers [x, y, z]")


def _grasp(spec, base: Path, robot=None) -> Grasp:
    from safeplan.geometry import shape_from_spec
    from safeplan.io.scenario import load_scenario, scenario_from_dict

    read_mapping(spec, 'field "grasp"', "the grasp", "with link, object, sensing")
    check_keys(spec, _GRASP_FIELDS, 'field "grasp"')
    link = spec.get("link")
    if not isinstance(link, str) or not link:
        raise InvalidInputError("the holding link's name is required", where='field "grasp.link"')
    if robot is not None:
        # before any frame check: a mistyped link is the real culprit
        try:
            robot.frame(link)
        except InvalidInputError as exc:
            raise InvalidInputError(
                str(exc).removeprefix(f"{exc.where}: "), where='field "grasp.link"'
            ) from None
    sensing = spec.get("sensing")
    if isinstance(sensing, Mapping):
        scen = scenario_from_dict(sensing, base)
    elif isinstance(sensing, str):
        scen = load_scenario(_resolve(base, sensing, 'field "grasp.sensing"'))
    else:
        raise InvalidInputError(
            "a scenario file or an inline scenario is required", where='field "grasp.sensing"'
        )
    if scen.space != "se3":
        raise InvalidInputError("a grasp needs 3-D (se3) sensing", where='field "grasp.sensing"')
    if scen.frame is not None and scen.frame != link:
        raise InvalidInputError(
            f"the sensing data are in frame {scen.frame!r}, but the object is held by {link!r}",
            where='field "grasp.sensing"',
        )
    if spec.get("object") is not None:
        shape = shape_from_spec(spec["object"], where='field "grasp.object"', base_dir=base)
    elif scen.object_shape is not None:
        shape = scen.object_shape
    else:
        raise InvalidInputError(
            "the object's shape is needed (here or in the sensing file)",
            where='field "grasp.object"',
        )
    touching = spec.get("touching", [])
    if not isinstance(touching, list) or not all(isinstance(t, str) for t in touching):
        raise InvalidInputError("expected a list of link names", where='field "grasp.touching"')
    return Grasp(link, shape, scen, tuple(touching))


def task_from_dict(doc, base_dir: str | Path = ".", source: str = "") -> Task:
    """Validate a task document (already parsed).

    Raises:
        InvalidInputError / PlanningError: naming the field.
    """
    from safeplan.margins import INFLATION_MODES

    base = Path(base_dir)
    read_mapping(doc, source or "task", "a task file")
    check_keys(doc, _TASK_FIELDS, "task")
    if "robot" not in doc:
        raise InvalidInputError("missing", where='field "robot"')
    robot = _robot(doc["robot"], base)
    scene = None
    if doc.get("scene") is not None:
        from safeplan.collision import load_scene, scene_from_dict

        if isinstance(doc["scene"], Mapping):
            scene = scene_from_dict(doc["scene"], base, source="task scene")
        else:
            scene = load_scene(_resolve(base, doc["scene"], 'field "scene"'), with_robot=True)
        # link padding and scale, allowed collisions, attached objects of a MoveIt scene
        robot = robot.with_scene(scene.robot_content)
        why = robot.world_frame_conflict(scene.frame)
        if why is not None:
            raise InvalidInputError(why, where='field "scene"')
    if doc.get("joint_limits") is not None:
        robot = robot.with_joint_limits(_joint_limits(doc["joint_limits"]))
    grasp = _grasp(doc["grasp"], base, robot) if doc.get("grasp") is not None else None
    if grasp is not None:
        robot.frame(grasp.link)  # raises if the link does not exist
        known = set(robot.link_names)
        bad = [t for t in grasp.touching if t not in known]
        if bad:
            raise InvalidInputError(f"unknown link(s) {bad}", where='field "grasp.touching"')
    request = None
    if doc.get("request") is not None:
        if "start" in doc or "goal" in doc:
            raise InvalidInputError(
                "give either request or start/goal, not both", where='field "request"'
            )
        request = load_motion_request(
            _resolve(base, doc["request"], 'field "request"'), robot.joint_names
        )
        start, goal = request.start, request.goal
    else:
        for k in ("start", "goal"):
            if k not in doc:
                raise InvalidInputError(
                    "missing (or give request: a MoveIt MotionPlanRequest)", where=f'field "{k}"'
                )
        start = read_vector(doc["start"], None, 'field "start"', JOINT_VALUE, what="joint values")
        goal = read_vector(doc["goal"], None, 'field "goal"', JOINT_VALUE, what="joint values")
    start = robot.configuration(start, where='field "start"')
    goal = robot.configuration(goal, where='field "goal"')
    inflation = doc.get("inflation", "swept")
    if inflation not in INFLATION_MODES:
        raise InvalidInputError(
            f"unknown inflation {short_repr(inflation)}; accepted: {list(INFLATION_MODES)}",
            where='field "inflation"',
        )
    default_time_s = 10.0
    if request is not None and request.allowed_planning_time_s is not None:
        default_time_s = request.allowed_planning_time_s  # the task's time_limit wins
    tl = read_number(doc.get("time_limit", default_time_s), 'field "time_limit"', TIME_LIMIT)
    seed = doc.get("seed", 1)
    if seed is not None:
        seed = read_integer(seed, 'field "seed"', 1, TOL.max_seed)
    planner = doc.get("planner", "RRTConnect")
    if not isinstance(planner, str):
        raise InvalidInputError("must be a planner name", where='field "planner"')
    simplify = doc.get("simplify", True)
    if not isinstance(simplify, bool):
        raise InvalidInputError("must be true or false", where='field "simplify"')
    method = doc.get("method")
    if method == "first-order":
        method = "first_order"
    if method is not None and method not in ("rigorous", "first_order"):
        raise InvalidInputError(
            f"unknown pose-bound method {short_repr(method)}; "
            "accepted: ['rigorous', 'first_order']",
            where='field "method"',
        )
    return Task(
        robot,
        scene,
        grasp,
        start,
        goal,
        planner,
        float(tl),
        seed,
        inflation,
        simplify,
        source,
        method,
    )


def load_task(path: str | Path) -> Task:
    """Load and validate a task file."""
    path = Path(path)
    doc = read_document(path)
    try:
        return task_from_dict(doc, path.parent, source=str(path))
    except InvalidInputError as exc:
        if exc.where and exc.where.startswith(str(path)):
            raise
        # str(exc) already starts with exc.where: name the file once, in front
        raise InvalidInputError(str(exc), where=str(path)) from None
