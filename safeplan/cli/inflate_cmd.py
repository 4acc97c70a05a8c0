"""``safeplan inflate SCENARIO``: the inflated held object, written for other stacks.

The object at its nominal pose in the scenario's frame (the frame its sensed data are
in), inflated (``--mode``: ``swept`` by default, ``padding`` or ``none``) so that its
convex pieces contain it at every pose the data allow, written as mesh files
(``--out``, one merged file or ``--pieces``), a MoveIt ``AttachedCollisionObject``
(``--moveit LINK OUT.yaml``), a MoveIt ``CollisionObject``
(``--moveit-collision-object OUT.yaml``) and a URDF link on a parent link
(``--urdf PARENT_LINK OUT.urdf``, the scenario frame placed in the parent by
``--parent-pose``). docs/formats.md, "Exported inflated geometry".

Exit codes: 0 written, 2 invalid input or an output that cannot be written, 3
inconsistent data or an unbounded pose, 4 missing extra (the full list is in
:mod:`safeplan.cli`).
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path

from safeplan.cli.output import (
    OutputError,
    add_method_argument,
    check_writable,
    guarantee_json,
    guarantee_line,
    method_of,
    print_json,
    write_atomic,
)
from safeplan.errors import InvalidInputError

__all__ = ["DEFAULT_ID", "MESH_SUFFIXES", "add_arguments", "run"]

#: suffixes ``--out`` accepts (the formats trimesh writes for us)
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb")
#: default MoveIt object id and URDF link name
DEFAULT_ID = "inflated_object"

_YAML_SUFFIXES = (".yaml", ".yml")
_MODE_TEXT = {
    "none": "the nominal object, not inflated",
    "padding": "the object grown by the scalar padding",
    "swept": "the swept hull over every pose the data allow",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register ``inflate`` arguments."""
    from safeplan.margins import INFLATION_MODES

    parser.add_argument("scenario", help="scenario file (JSON or YAML) with an 'object'")
    parser.add_argument(
        "--mode",
        choices=INFLATION_MODES,
        default="swept",
        help="swept hull (default), the object grown by the scalar padding, or none",
    )
    parser.add_argument(
        "--out",
        metavar="FILE",
        help="mesh file (.stl, .obj, .ply, .glb), metres, scenario frame",
    )
    parser.add_argument(
        "--pieces",
        action="store_true",
        help="with --out: one file per convex piece (FILE's stem + _0, _1, ...)",
    )
    parser.add_argument(
        "--moveit",
        nargs=2,
        metavar=("LINK", "OUT"),
        help="MoveIt AttachedCollisionObject YAML on robot link LINK (object in the "
        "scenario frame)",
    )
    parser.add_argument(
        "--touch",
        nargs="+",
        default=[],
        metavar="LINK",
        help="with --moveit: the touch_links (links allowed to touch the object)",
    )
    parser.add_argument(
        "--moveit-collision-object",
        metavar="OUT",
        help="MoveIt CollisionObject YAML (a sensed object in a scene), scenario frame",
    )
    parser.add_argument(
        "--urdf",
        nargs=2,
        metavar=("PARENT_LINK", "OUT"),
        help="URDF with a link fixed to PARENT_LINK, its mesh (OUT's stem + .stl) "
        "in PARENT_LINK's frame",
    )
    parser.add_argument(
        "--parent-pose",
        nargs=7,
        type=float,
        metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
        help="with --urdf: pose of the scenario frame in PARENT_LINK (metres, "
        "quaternion; default identity)",
    )
    parser.add_argument(
        "--id",
        default=DEFAULT_ID,
        metavar="NAME",
        help=f"MoveIt object id and URDF link name (default {DEFAULT_ID})",
    )
    parser.add_argument(
        "--frame",
        metavar="NAME",
        help="the scenario frame's name when the scenario names none (MoveIt header)",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    add_method_argument(parser)


@dataclass(frozen=True)
class _Outputs:
    """The validated output files (None: not asked for)."""

    mesh: Path | None
    moveit: Path | None
    collision_object: Path | None
    urdf: Path | None
    urdf_mesh: Path | None


def _name(value: str, flag: str) -> str:
    if not value or value != value.strip() or any(c.isspace() for c in value):
        raise InvalidInputError(
            f"expected a name without spaces, got {value!r}", where=f"flag {flag}"
        )
    return value


def _suffixed(path: str, suffixes: tuple[str, ...], flag: str) -> Path:
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        got = f'"{p.suffix}"' if p.suffix else "no suffix"
        raise InvalidInputError(
            f"{path}: unknown file type ({got}; accepted: {', '.join(suffixes)})",
            where=f"flag {flag}",
        )
    return p


def _piece_paths(out: Path, count: int) -> list[Path]:
    return [out.with_name(f"{out.stem}_{i}{out.suffix}") for i in range(count)]


def _validate(args: argparse.Namespace) -> _Outputs:
    """Check every flag before any work; the message names the flag.

    Raises:
        InvalidInputError: a bad suffix, name or combination of flags.
        OutputError: an output that clearly cannot be written.
    """
    if args.pieces and args.out is None:
        raise InvalidInputError("--pieces needs --out FILE", where="flag --pieces")
    if args.touch and args.moveit is None:
        raise InvalidInputError("--touch needs --moveit LINK OUT", where="flag --touch")
    if args.parent_pose is not None and args.urdf is None:
        raise InvalidInputError(
            "--parent-pose needs --urdf PARENT_LINK OUT", where="flag --parent-pose"
        )
    _name(args.id, "--id")
    if args.frame is not None:
        _name(args.frame, "--frame")
    for t in args.touch:
        _name(t, "--touch")
    mesh = None if args.out is None else _suffixed(args.out, MESH_SUFFIXES, "--out")
    moveit = None
    if args.moveit is not None:
        _name(args.moveit[0], "--moveit (LINK)")
        moveit = _suffixed(args.moveit[1], _YAML_SUFFIXES, "--moveit (OUT)")
    collision_object = None
    if args.moveit_collision_object is not None:
        collision_object = _suffixed(
            args.moveit_collision_object, _YAML_SUFFIXES, "--moveit-collision-object"
        )
    urdf = urdf_mesh = None
    if args.urdf is not None:
        _name(args.urdf[0], "--urdf (PARENT_LINK)")
        urdf = _suffixed(args.urdf[1], (".urdf",), "--urdf (OUT)")
        urdf_mesh = urdf.with_suffix(".stl")
    named = [("--out", mesh), ("--moveit", moveit)]
    named += [("--moveit-collision-object", collision_object)]
    named += [("--urdf", urdf), ("--urdf (its mesh)", urdf_mesh)]
    seen: dict[str, str] = {}
    for flag, p in named:
        if p is None:
            continue
        try:
            check_writable(p)
        except OutputError as exc:
            raise OutputError(f"{p} (flag {flag})", exc.reason) from exc
        key = os.path.realpath(p)
        if key in seen:
            raise InvalidInputError(
                f"{p} is also the file of {seen[key]}: give different files",
                where=f"flag {flag}",
            )
        seen[key] = flag
    return _Outputs(mesh, moveit, collision_object, urdf, urdf_mesh)


def _frame_name(args: argparse.Namespace, scenario_frame: str | None, needed: bool) -> str | None:
    """The scenario frame's name: the file's, else ``--frame``.

    Raises:
        InvalidInputError: ``--frame`` contradicts the file, or a MoveIt document needs a
            frame and neither names one.
    """
    if scenario_frame is not None and args.frame is not None and args.frame != scenario_frame:
        raise InvalidInputError(
            f'the scenario\'s data are in frame "{scenario_frame}", not "{args.frame}"',
            where="flag --frame",
        )
    frame = scenario_frame or args.frame
    if frame is None and needed:
        raise InvalidInputError(
            'the scenario names no "frame" and a MoveIt document needs header.frame_id: '
            "give --frame NAME (the frame the sensed data are in)",
            where=args.scenario,
        )
    return frame


def run(args: argparse.Namespace) -> int:
    """Build the inflated geometry, write the files, print the summary; returns 0."""
    from safeplan.adapters import trimesh_
    from safeplan.cli.margin_cmd import load_margin_model
    from safeplan.collision import pose_matrix
    from safeplan.io import export
    from safeplan.margins import export_geometry

    outputs = _validate(args)
    T_parent_frame = None
    if outputs.urdf is not None:
        pose = args.parent_pose if args.parent_pose is not None else [0, 0, 0, 0, 0, 0, 1]
        T_parent_frame = pose_matrix(pose[:3], pose[3:], where="flag --parent-pose")
    bounds, model, scen = load_margin_model(args.scenario, pose_method=method_of(args))
    needed = outputs.moveit is not None or outputs.collision_object is not None
    frame = _frame_name(args, scen.frame, needed)
    geometry = export_geometry(model, bounds.nominal.homogeneous(), args.mode)
    meshes = [(p.vertices, p.triangles) for p in geometry.pieces]
    frame_label = frame or "(unnamed)"
    files: list[dict] = []

    def wrote(path: Path, kind: str, in_frame: str) -> None:
        files.append({"path": str(path), "kind": kind, "frame": in_frame})

    if outputs.mesh is not None:
        suffix = outputs.mesh.suffix
        if args.pieces:
            for p, (V, F) in zip(_piece_paths(outputs.mesh, len(meshes)), meshes, strict=True):
                wrote(write_atomic(p, trimesh_.export_mesh(V, F, suffix)), "mesh", frame_label)
        else:
            V, F = geometry.merged()
            data = trimesh_.export_mesh(V, F, suffix)
            wrote(write_atomic(outputs.mesh, data), "mesh", frame_label)
    if outputs.moveit is not None:
        link = args.moveit[0]
        doc = export.moveit_attached_object(meshes, args.id, str(frame), link, args.touch)
        wrote(write_atomic(outputs.moveit, export.yaml_text(doc)), "moveit attached", str(frame))
    if outputs.collision_object is not None:
        doc = export.moveit_collision_object(meshes, args.id, str(frame))
        path = write_atomic(outputs.collision_object, export.yaml_text(doc))
        wrote(path, "moveit collision object", str(frame))
    if outputs.urdf is not None and outputs.urdf_mesh is not None and T_parent_frame is not None:
        parent = args.urdf[0]
        V, F = geometry.transformed(T_parent_frame).merged()
        wrote(
            write_atomic(outputs.urdf_mesh, trimesh_.export_mesh(V, F, ".stl")),
            "urdf mesh",
            parent,
        )
        text = export.urdf_link(args.id, parent, outputs.urdf_mesh.name)
        wrote(write_atomic(outputs.urdf, text), "urdf", parent)
    doc = {
        "mode": geometry.mode,
        "object": model.shape.kind,
        "frame": frame,
        "pieces": [
            {
                "vertices": len(p.vertices),
                "triangles": len(p.triangles),
                "volume_m3": p.volume_m3,
            }
            for p in geometry.pieces
        ],
        "vertices": geometry.vertex_count,
        "triangles": geometry.triangle_count,
        "volume_m3": geometry.volume_m3,
        "nominal_volume_m3": geometry.nominal_volume_m3,
        "pad_m": geometry.pad_m,
        "files": files,
        **guarantee_json(model.polytope),
    }
    if args.json:
        print_json(doc)
        return 0
    _print_summary(doc, model)
    return 0


def _print_summary(doc: dict, model) -> None:
    n = len(doc["pieces"])
    frame = "unnamed" if doc["frame"] is None else f'"{doc["frame"]}"'
    print(f"object: {doc['object']}; mode {doc['mode']}: {_MODE_TEXT[doc['mode']]}")
    if doc["mode"] != "none":
        print(guarantee_line(model.polytope))
    if doc["mode"] == "padding":
        print(f"padding: {1e3 * doc['pad_m']:.3f} mm")
    print(
        f"geometry: {n} convex piece{'s' if n != 1 else ''}, {doc['vertices']} vertices, "
        f"{doc['triangles']} triangles; scenario frame {frame}, object at its nominal pose"
    )
    vol, nom = 1e6 * doc["volume_m3"], 1e6 * doc["nominal_volume_m3"]
    ratio = f" (x{vol / nom:.3f})" if nom > 0.0 else ""
    print(f"volume: {vol:.3f} cm^3 inflated, {nom:.3f} cm^3 nominal{ratio}")
    if not doc["files"]:
        print("files: none written (give --out, --moveit, --moveit-collision-object or --urdf)")
    for f in doc["files"]:
        print(f'wrote {f["path"]} ({f["kind"]}, frame "{f["frame"]}", metres)')
