"""The views safeplan draws: a task (and its plan) and a sensing scenario.

:func:`task_view` shows the robot's links (their collision geometry, as the planner
checks them), the scene's obstacles, the held object at its nominal pose and its
inflated geometry (the swept hull: every pose the data allow), animated along the
path, and the closest approach along the path (the pair, its witness points and the
distance). :func:`scenario_view` shows a scenario's object, its swept hull, the sensed
features with their error bounds and, with a scene, each obstacle with the separating
direction and slack of the directional clearance test.

Both return a :class:`~safeplan.view.model.ViewScene`; :func:`safeplan.view.write_html`
writes it. The view is the pipeline's last stage: it reads every earlier one.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from safeplan.errors import InvalidInputError
from safeplan.tolerances import TOL
from safeplan.view.model import (
    ViewEntry,
    ViewPart,
    ViewScene,
    arrow_mesh,
    ball_mesh,
    cluster_mesh,
    cone_mesh,
    convex_mesh,
    disc_mesh,
    merge_meshes,
    shape_mesh,
    tube_mesh,
)

__all__ = ["FPS", "scenario_view", "task_view"]

#: animation frames per second (the meshcat page plays at this rate)
FPS = 30
#: what pair labels call the held object's pieces
_ATTACHED = "<attached>"


def _node_name(name: str) -> str:
    """A scene-graph path segment for ``name`` (no ``/``, never empty)."""
    return name.replace("/", "_").strip() or "_"


def _apply(T: np.ndarray, V: np.ndarray) -> np.ndarray:
    return V @ T[:3, :3].T + T[:3, 3]


def _mm(v: float) -> str:
    return f"{1e3 * v:.2f} mm"


# ------------------------------------------------------------------------- task view


def _frames(path: np.ndarray) -> np.ndarray:
    """Configurations along ``path`` (m, dof), at most ``TOL.view_step_rad`` apart.

    At most ``TOL.view_max_frames`` in all: a longer path gets a coarser step.
    """
    if len(path) == 1:
        return path.copy()
    steps = [float(np.max(np.abs(b - a))) for a, b in itertools.pairwise(path)]
    step = max(TOL.view_step_rad, sum(steps) / max(TOL.view_max_frames - len(path), 1))
    out = [path[0]]
    for (a, b), s in zip(itertools.pairwise(path), steps, strict=True):
        n = max(1, int(np.ceil(s / step)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * (k / n))
    return np.array(out)


def _closest_approach(validity, Q: np.ndarray):
    """The closest pair over the frames ``Q``, refined between the frames around the best.

    Returns:
        ``(distance_m, pair, point_a, point_b, frame)``; pair -1 when nothing is checked.
    """
    best = (np.inf, -1, None, None, 0)
    dists = []
    for k, q in enumerate(Q):
        dk, pk, ak, bk = validity.closest_points(q)
        dists.append(dk)
        if pk >= 0 and dk < best[0]:
            best = (dk, pk, ak, bk, k)
    if best[1] < 0 or len(Q) < 2:
        return best
    # the minimum between frames: a finer search on the segments next to the lowest frames
    for k in np.argsort(dists)[: TOL.view_refine_frames].tolist():
        for a, b in ((k - 1, k), (k, k + 1)):
            if a < 0 or b >= len(Q):
                continue
            for s in np.linspace(0.0, 1.0, TOL.view_refine_steps + 1)[1:-1]:
                q = Q[a] + (Q[b] - Q[a]) * s
                dk, pk, ak, bk = validity.closest_points(q)
                if pk >= 0 and dk < best[0]:
                    best = (dk, pk, ak, bk, a if s < 0.5 else b)
    return best


def _pair_name(name: str, link_of: dict[str, str]) -> str:
    if name.startswith(_ATTACHED):
        return "held object (inflated)"
    return link_of.get(name, name)


def task_view(
    task,
    run=None,
    path: ArrayLike | None = None,
    *,
    inflation: str | None = None,
    title: str = "",
    certified_min_m: float | None = None,
) -> ViewScene:
    """The view of a task: robot, obstacles, held object and swept hull along a path.

    Args:
        task: a :class:`~safeplan.io.Task`.
        run: the :class:`~safeplan.pipeline.TaskRun` of the task (its grasp, checker and
            path are used), or None.
        path: (m, dof) joint path to animate when there is no ``run`` (a plan file's);
            None and no run: the robot at the task's start.
        inflation: the inflation mode without a run (default: the task's).
        title: the page title (default: from the task's source).
        certified_min_m: the certified lower bound on the path's clearance (a plan
            file's ``min_clearance_m``), shown with the closest approach.

    Raises:
        InvalidInputError: a path of the wrong shape.
        InconsistentDataError / UnboundedError: the grasp's sensing (without a run).
    """
    from safeplan.pipeline import prepare_grasp
    from safeplan.planning import SafetyChecker

    robot = task.robot
    grasp = run.grasp if run is not None else None
    if grasp is None and task.grasp is not None:
        grasp = prepare_grasp(task.grasp, inflation or task.inflation, task.method)
    checker = run.checker if run is not None else None
    if checker is None:
        checker = SafetyChecker(robot, task.scene, grasp.attached if grasp else None)
    if run is not None and run.result.solved:
        P = np.asarray(run.result.path, float)
        certified_min_m = float(run.result.min_clearance_m)
    elif path is not None:
        P = np.asarray(path, float)
        if P.ndim != 2 or P.shape[1] != robot.dof or len(P) < 1:
            raise InvalidInputError(
                f"expected an (m, {robot.dof}) joint path, got shape {P.shape}", where="path"
            )
        if not np.all(np.isfinite(P)):
            raise InvalidInputError("joint values must be finite", where="path")
    else:
        P = np.asarray(task.start, float)[None, :]
    Q = _frames(P)

    parts: list[ViewPart] = []
    entries: list[ViewEntry] = []
    tracks: dict[str, np.ndarray] = {}
    link_of: dict[str, str] = {}
    J = np.array([robot.joint_placements(q).copy() for q in Q])  # (k, dof + 1, 4, 4)

    # held object first: the page's probe follows the first animated node
    if grasp is not None and task.grasp is not None:
        frame = robot.frame(task.grasp.link)
        T_joint_object = frame.T_joint_frame @ grasp.attached.T_link_object
        tracks["object"] = J[:, frame.joint] @ T_joint_object
        V, F = merge_meshes([shape_mesh(s) for s in _nominal_pieces(task.grasp.shape)])
        parts.append(ViewPart("object", "nominal", "nominal", V, F, "held object (nominal pose)"))
        inflated = grasp.inflated
        V, F = merge_meshes([convex_mesh(p.hull_vertices()) for p in inflated.pieces])
        label = f"held object, inflated ({inflated.mode}): {len(V)} vertices"
        parts.append(ViewPart("object", "swept", "swept", V, F, label))
        entries.append(ViewEntry("held object", "nominal", f"in {task.grasp.link}"))
        entries.append(ViewEntry(f"inflated ({inflated.mode})", "swept", f"{len(V)} hull vertices"))

    nodes: dict[str, int] = {}
    visual_parts, visual_note = _visual_parts(robot, nodes)
    # with visual meshes the collision geometry is drawn translucent over them
    hull_kind = "robot_hull" if visual_parts else "robot"
    for lp in robot.pieces:
        body = _node_name(lp.body)
        node = f"robot/{body}"
        nodes.setdefault(node, lp.joint)
        link_of[lp.name] = lp.body
        V, F = convex_mesh(lp.piece.vertices)
        parts.append(
            ViewPart(node, _node_name(lp.name), hull_kind, _apply(lp.T_joint_piece, V), F, lp.body)
        )
    for node, V, F, label in visual_parts:
        parts.append(ViewPart(node, f"visual_{len(parts)}", "visual", V, F, label))
    for node, joint in nodes.items():
        tracks[node] = J[:, joint]
        entries.append(ViewEntry(node.split("/", 1)[1], "robot"))

    opaque = 0
    for obs in task.scene.obstacles if task.scene is not None else ():
        opaque += len(obs.opaque)
        drawn = _obstacle_parts(task.scene, obs)
        if not drawn:
            continue
        parts.extend(drawn)
        entries.append(ViewEntry(obs.name, "obstacle", _sensed_note(task.scene, obs.name)))

    notes: list[str] = []
    d, pair, p_a, p_b, at = _closest_approach(checker.validity, Q)
    closest_node = ""
    if pair >= 0 and p_a is not None and p_b is not None:
        a_name, b_name = (_pair_name(n, link_of) for n in checker.validity.pair_label(pair))
        scale = max(float(np.linalg.norm(p_b - p_a)), 0.0)
        radius = TOL.view_marker_m
        marker = merge_meshes(
            [
                tube_mesh(p_a, p_b, 0.4 * radius) if scale > 0 else ball_mesh(p_a, radius),
                ball_mesh(p_a, radius),
                ball_mesh(p_b, radius),
            ]
        )
        when = f"t = {at / FPS:.2f} s" if len(Q) > 1 else "at the start"
        text = f"closest approach: {a_name} - {b_name}: {_mm(d)} ({when}, sampled)"
        parts.append(ViewPart("closest", "marker", "closest", *marker, text))
        closest_node = "closest"
        if certified_min_m is not None:
            text += f"; certified lower bound over the whole path {_mm(certified_min_m)}"
        notes.append(text)
        entries.append(ViewEntry("closest approach", "closest", f"{a_name} - {b_name} {_mm(d)}"))
    if len(P) > 1:
        notes.insert(0, f"path: {len(P)} waypoints, {len(Q)} frames ({len(Q) / FPS:.1f} s)")
    else:
        notes.insert(0, "no path: the robot at the task's start")
    if opaque:
        notes.append(f"{opaque} opaque obstacle geometries (FCL-only) are not drawn")
    if visual_note:
        notes.append(visual_note)
    name = title or (f"safeplan view: {task.source}" if task.source else "safeplan view: task")
    animated = len(Q) > 1
    return ViewScene(
        title=name,
        parts=tuple(parts),
        poses={n: Ts[0] for n, Ts in tracks.items()},
        times_s=np.arange(len(Q)) / FPS if animated else None,
        tracks=tracks if animated else {},
        entries=tuple(entries),
        notes=tuple(notes),
        closest_node=closest_node,
    )


def _visual_parts(robot, nodes: dict[str, int]) -> tuple[list, str]:
    """The robot's visual meshes as ``(node, V, F, label)`` in joint frames, and a note.

    Registers the joint of every node it draws on in ``nodes``. Meshes are merged by
    :func:`~safeplan.view.model.cluster_mesh` on the finest grid (from
    ``TOL.view_visual_cell_m``, doubling) that keeps them within
    ``TOL.view_visual_triangles``.
    """
    visuals, note = robot.visuals()
    link_joint = {lp.link: (lp.body, lp.joint) for lp in robot.pieces}
    raw = []
    for v in visuals:
        body, joint = link_joint.get(v.link, (v.link, v.joint))
        if joint != v.joint:  # a link merged onto another joint: its own joint moves it
            body = v.link
        if v.shape is not None:
            V, F = shape_mesh(v.shape)
        else:
            assert v.vertices is not None and v.triangles is not None
            V, F = v.vertices, v.triangles
        raw.append((f"robot/{_node_name(body)}", v.joint, v.T_joint_geometry, V, F, v.link))
    meshes = [(r[3], r[4]) for r in raw]
    total = sum(len(F) for _, F in meshes)
    cell, used = TOL.view_visual_cell_m, 0.0  # used: the grid that made ``meshes``
    while total > TOL.view_visual_triangles and cell < 1.0:
        meshes = [cluster_mesh(r[3], r[4], cell) for r in raw]
        total = sum(len(F) for _, F in meshes)
        cell, used = 2.0 * cell, cell
    out = []
    for (node, joint, T, _, _, link), (V, F) in zip(raw, meshes, strict=True):
        if not len(F):
            continue
        nodes.setdefault(node, joint)
        out.append((node, _apply(T, V), F, f"{link} (visual mesh)"))
    if used:
        simplified = f"visual meshes merged on a {1e3 * used:.0f} mm grid ({total} triangles)"
        note = f"{note}; {simplified}" if note else simplified
    return out, note


def _posed_meshes(obs) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(V, F)`` of each part of an obstacle, placed in the scene frame."""
    out = []
    for p, T in obs.world_parts():
        V, F = shape_mesh(p)
        out.append((_apply(T, V), F))
    return out


def _obstacle_parts(scene, obs) -> list[ViewPart]:
    """An obstacle's drawn parts; a sensed one at its nominal pose and its swept hull."""
    node = f"obstacles/{_node_name(obs.name)}"
    sensed = scene.sensed_obstacle(obs.name)
    shown = sensed.nominal if sensed is not None else obs
    pieces = _posed_meshes(shown)
    if not pieces:
        return []
    V, F = merge_meshes(pieces)
    label = f"obstacle {obs.name}" + (" (nominal pose)" if sensed is not None else "")
    out = [ViewPart(node, "shape", "obstacle", V, F, label)]
    if sensed is not None:
        V, F = merge_meshes(_posed_meshes(obs))
        text = f"obstacle {obs.name}: swept hull (every pose its sensing allows)"
        out.append(ViewPart(f"{node}_swept", "shape", "swept", V, F, text))
    return out


def _sensed_note(scene, name: str) -> str:
    """``"located by sensing"`` for a sensed obstacle of ``scene``, else ``""``."""
    return "located by sensing" if scene.sensed_obstacle(name) is not None else ""


def _nominal_pieces(shape) -> tuple[Any, ...]:
    """The object itself: one shape (a non-convex mesh keeps its own triangles)."""
    return (shape,)


# --------------------------------------------------------------------- scenario view


def _bound(feature, field: str) -> float | None:
    vals = feature.bounds_given.get(field)
    if vals is None:
        return None
    return float(np.max(np.abs(np.asarray(vals, float))))


def _feature_parts(feature, T: np.ndarray, size: float, k: int) -> list[ViewPart]:
    """Markers of one sensed feature in the view's frame (``T``: view from data frame)."""
    if len(feature.point) != 3:
        return []
    p = _apply(T, np.asarray(feature.point, float)[None, :])[0]
    dot = TOL.view_marker_m
    meshes = [ball_mesh(p, dot)]
    details = []
    pos = _bound(feature, "position")
    if pos is not None:
        meshes.append(ball_mesh(p, max(pos, dot)))
        details.append(f"position within {_mm(pos)}")
    if feature.direction is not None:
        n = T[:3, :3] @ np.asarray(feature.direction, float)
        length = 0.35 * size
        if feature.kind == "edge":
            meshes.append(tube_mesh(p - 0.5 * length * n, p + 0.5 * length * n, 0.25 * dot))
        else:
            meshes.append(arrow_mesh(p, length * n, 0.25 * dot))
        tilt = _bound(feature, "tilt")
        if tilt is not None:
            shown = max(tilt, np.radians(TOL.view_min_cone_deg))
            meshes.append(cone_mesh(p, n, shown, 0.8 * length))
            details.append(f"tilt within {np.degrees(tilt):.2f} deg")
        offset = _bound(feature, "offset")
        if offset is not None and feature.kind != "edge":
            meshes.append(disc_mesh(p, n, 0.12 * size, max(2.0 * offset, 0.2 * dot)))
            details.append(f"offset within {_mm(offset)}")
    V, F = merge_meshes(meshes)
    name = f"feature_{k}"
    label = f"{feature.label}: {feature.kind}" + (f" ({', '.join(details)})" if details else "")
    return [ViewPart(f"features/{name}", "markers", "contact", V, F, label)]


def scenario_view(
    bounds,
    model,
    scenario,
    scene=None,
    T_scene_data: ArrayLike | None = None,
    *,
    title: str = "",
) -> ViewScene:
    """The view of a sensing scenario: object, swept hull, features, obstacles.

    Args:
        bounds: the scenario's :class:`~safeplan.pose.PoseBounds`.
        model: its :class:`~safeplan.margins.MarginModel`.
        scenario: the :class:`~safeplan.io.scenario.Scenario` (its features are drawn).
        scene: a :class:`~safeplan.collision.Scene`, or None: with one, each obstacle is
            drawn with the directional test's separating direction and slack.
        T_scene_data: (4, 4) pose of the scenario's frame in the scene's frame
            (identity by default; see ``safeplan check --pose``).
        title: the page title.
    """
    from safeplan.collision import check_clearance
    from safeplan.margins import inflate

    T = np.eye(4) if T_scene_data is None else np.asarray(T_scene_data, float)
    T_obj = T @ bounds.nominal.homogeneous()
    shape = model.shape
    size = max(float(shape.radius_m), TOL.view_marker_m)
    parts: list[ViewPart] = []
    entries: list[ViewEntry] = []
    notes: list[str] = []
    V, F = shape_mesh(shape)
    parts.append(ViewPart("object", "nominal", "nominal", V, F, "object (nominal pose)"))
    geo = inflate(model, "swept")
    V, F = merge_meshes([convex_mesh(p.hull_vertices()) for p in geo.pieces])
    parts.append(ViewPart("object", "swept", "swept", V, F, f"swept hull: {len(V)} vertices"))
    entries.append(ViewEntry("object", "nominal", f"frame {scenario.frame or '(unnamed)'}"))
    entries.append(ViewEntry("swept hull", "swept", f"{len(V)} vertices"))
    for k, f in enumerate(scenario.features):
        fp = _feature_parts(f, T, size, k)
        parts.extend(fp)
        if fp:
            entries.append(ViewEntry(f.name or f"feature {k}", "contact", f.kind))
    if scene is not None:
        report = check_clearance(model, T_obj, scene)
        for obs, res in zip(scene.obstacles, report.obstacles, strict=True):
            parts.extend(_obstacle_parts(scene, obs))
            slack = "" if res.slack_m is None else f", slack {_mm(res.slack_m)}"
            detail = f"{res.status} ({res.decided_by}){slack}"
            if res.obstacle_margin_m is not None:
                detail += (
                    f"; {_sensed_note(scene, obs.name)}: margins object {_mm(res.margin_m or 0.0)}"
                    f" + obstacle {_mm(res.obstacle_margin_m)}"
                )
            entries.append(ViewEntry(obs.name, "obstacle", detail))
            if res.normal is not None and res.point_object is not None:
                n = np.asarray(res.normal, float)
                length = max(float(res.gap_m or 0.0), 0.25 * size)
                V, F = arrow_mesh(
                    np.asarray(res.point_object, float), length * n, 0.3 * TOL.view_marker_m
                )
                label = f"{obs.name}: separating direction, {detail}"
                parts.append(
                    ViewPart(
                        f"separation/{_node_name(obs.name)}", "arrow", "separation", V, F, label
                    )
                )
        verdict = "SAFE" if report.safe else report.status.upper()
        notes.append(f"clearance check: {verdict} (every pose consistent with the data)")
    notes.insert(
        0, f"{len(scenario.features)} sensed features, pose guarantee: {model.polytope.guarantee}"
    )
    return ViewScene(
        title=title or "safeplan view: scenario",
        parts=tuple(parts),
        poses={"object": T_obj},
        entries=tuple(entries),
        notes=tuple(notes),
    )
