"""What the CLI commands write: text tables, strict JSON, output files and stdout.

Every file the CLI writes goes through :func:`write_atomic` (a temporary file in
the same directory, then ``os.replace``), so a failed write leaves the previous
file intact; every JSON document goes through :func:`json_text` (strict JSON:
non-finite numbers become the strings ``"Infinity"``, ``"-Infinity"``, ``"NaN"``).
:func:`guarded_stdout` keeps a closed or broken standard output from ending a
command with a traceback.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import sys
from collections.abc import Iterator
from typing import IO, TYPE_CHECKING

import numpy as np

from safeplan.errors import OutputError
from safeplan.io.files import check_writable, one_line, write_atomic

if TYPE_CHECKING:
    from safeplan.pose.estimate import PoseBounds

__all__ = [
    "OutputError",
    "StdoutGuard",
    "add_method_argument",
    "check_writable",
    "format_pose_bounds",
    "guarantee_json",
    "guarantee_line",
    "guarded_stdout",
    "json_text",
    "method_of",
    "one_line",
    "print_json",
    "symmetry_line",
    "table_cell",
    "write_atomic",
]


# ------------------------------------------------------------------------ strict JSON
def _strict(value: object) -> object:
    """``value`` with numpy scalars / arrays made plain and non-finite floats made strings."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return _strict(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isfinite(v):
            return v
        if math.isnan(v):
            return "NaN"
        return "Infinity" if v > 0 else "-Infinity"
    return value


def json_text(doc: object, indent: int | None = 2) -> str:
    """``doc`` as strict JSON text (RFC 8259: no ``NaN`` / ``Infinity`` literals).

    Non-finite numbers are written as the strings ``"Infinity"``, ``"-Infinity"`` and
    ``"NaN"``, which ``float()`` in Python and ``Number()`` in JavaScript read back.
    Fields documented as ``null`` for "unbounded" (the ``bounds`` extents) are
    converted by their producer before this.
    """
    return json.dumps(_strict(doc), indent=indent, allow_nan=False)


def print_json(doc: object, indent: int | None = 2) -> None:
    """Print ``doc`` to stdout as strict JSON (see :func:`json_text`)."""
    print(json_text(doc, indent))


# --------------------------------------------------------------------------- stdout
class StdoutGuard:
    """A stand-in for ``sys.stdout`` whose write errors do not raise.

    A reader that went away (``EPIPE``: ``safeplan ... | head``) is not an error:
    the rest of the output is dropped, the command finishes and its exit code
    stands. Any other write error (disk full, closed descriptor) is kept in
    :attr:`error` for the caller to report. Either way the descriptor is pointed at
    ``/dev/null`` so that the interpreter's final flush cannot fail again.

    Attributes:
        broken: the reader closed the pipe.
        error: the first write error other than a broken pipe, or None.
    """

    def __init__(self, stream: IO[str]) -> None:
        self._stream = stream
        self.broken = False
        self.error: OSError | None = None

    @property
    def failed(self) -> bool:
        """True once a write failed (output is being dropped)."""
        return self.broken or self.error is not None

    def write(self, text: str) -> int:
        """Write ``text`` unless an earlier write failed; never raises OSError."""
        if not self.failed:
            try:
                self._stream.write(text)
            except OSError as exc:
                self._fail(exc)
            except ValueError:  # "I/O operation on closed file"
                self._fail(OSError(errno.EBADF, "it is closed"))
        return len(text)

    def flush(self) -> None:
        """Flush the stream; never raises OSError."""
        if not self.failed:
            try:
                self._stream.flush()
            except OSError as exc:
                self._fail(exc)
            except ValueError:
                self._fail(OSError(errno.EBADF, "it is closed"))

    def _fail(self, exc: OSError) -> None:
        if isinstance(exc, BrokenPipeError) or exc.errno == errno.EPIPE:
            self.broken = True
        else:
            self.error = exc
        try:
            fd = self._stream.fileno()
        except (OSError, ValueError, AttributeError):
            return  # not backed by a descriptor (a test's capture buffer)
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, fd)
        finally:
            os.close(null)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def guarded_stdout() -> Iterator[StdoutGuard]:
    """Route ``sys.stdout`` through a :class:`StdoutGuard` for a while, then flush it.

    Raises:
        OutputError: on entry, when there is no standard output (file descriptor 1
            was closed before the process started).
    """
    original = sys.stdout
    if original is None:
        raise OutputError("stdout", "it is closed")
    guard = StdoutGuard(original)
    sys.stdout = guard
    try:
        yield guard
    finally:
        guard.flush()
        sys.stdout = original


# ------------------------------------------------------------------------ documents
def kernel_notice() -> None:
    """One stderr line before the planning kernels compile (the first run after install)."""
    from safeplan.adapters import numba_

    if not numba_.available():
        return
    from safeplan.planning import kernel

    if not kernel.compiled():
        print(
            "safeplan: compiling the planning kernels (once per installation, about a minute)",
            file=sys.stderr,
            flush=True,
        )


def add_method_argument(parser) -> None:
    """Register ``--method rigorous|first-order`` (the pose-bound method) on ``parser``."""
    from safeplan.pose.estimate import METHODS

    parser.add_argument(
        "--method",
        choices=tuple(m.replace("_", "-") for m in METHODS),
        help="pose bounds: the guaranteed enclosure (default) or the report's first-order "
        "polytope (not guaranteed)",
    )


def method_of(args) -> str | None:
    """The API name of ``--method`` (None when not given: the file's choice stands)."""
    m = getattr(args, "method", None)
    return None if m is None else m.replace("-", "_")


def guarantee_json(P) -> dict:
    """What a polytope guarantees, for JSON documents (:meth:`PosePolytope.guarantee_dict`)."""
    return P.guarantee_dict()


def symmetry_line(model) -> str | None:
    """A line for margins whose free pose directions only turn the object onto itself."""
    k = int(getattr(model, "symmetric_free", 0))
    if not k:
        return None
    return (
        f"free directions: {k}, each only turning the {model.shape.kind} onto itself "
        "(about its own axis or centre): they occupy no new space, margins are bounded"
    )


def guarantee_line(P) -> str:
    """One line saying which polytope this is."""
    if P.guarantee != "rigorous":
        return "pose bounds: first order (the report's linearisation; not guaranteed)"
    from safeplan.pose.enclosure import describe_trust_region

    free = "" if P.bounded else ", in the slice orthogonal to the free directions"
    return (
        "pose bounds: guaranteed (every exactly consistent pose within the trust region "
        f"{describe_trust_region(P.trust_region, P.chart)}{free})"
    )


def sensed_lines(scene, mode: str | None = None) -> list[str]:
    """One line per obstacle of ``scene`` located by sensing (its bounds and geometry).

    Args:
        scene: the scene.
        mode: the inflation mode a planner uses for it, or None for a clearance check
            (margins, then the swept hull).
    """
    out = []
    for s in scene.sensed:
        t = s.T_nominal[:3, 3] * 1e3
        kind = "guaranteed" if s.guarantee == "rigorous" else "first-order (not guaranteed)"
        hull = (
            f"swept hull of {len(s.swept.pieces)} piece(s), "
            f"{sum(len(p) for p in s.swept.pieces)} vertices"
        )
        use = {
            None: f"its margins, then its {hull}",
            "swept": f"planned around its {hull}",
            "padding": "planned around its shape grown by "
            f"{1e3 * s.margins.padding.padding_m:.2f} mm",
            "none": "planned around its nominal pose (its uncertainty ignored)",
        }[mode]
        out.append(
            f'sensed obstacle "{s.name}": {len(s.bounds.features)} features from {s.sensing}, '
            f"{kind} pose bounds, nominal at ({t[0]:.1f}, {t[1]:.1f}, {t[2]:.1f}) mm; {use}"
        )
    return out


def sensed_json(scene) -> list[dict]:
    """The sensed obstacles of ``scene`` for a JSON document."""
    return [s.as_dict() for s in scene.sensed]


def table_cell(value: float, width: int = 12, decimals: int = 4) -> str:
    """A right-aligned number of ``width`` characters (at least one space before it).

    ``decimals`` decimals where they fit, else as many significant digits as fit (five
    at most), so large values keep the columns apart; non-finite values read
    ``unbounded``.
    """
    if not np.isfinite(value):
        return f"{'unbounded':>{width}}"
    for fmt in (f".{decimals}f", ".5g", ".4g", ".3g", ".2g", ".1g"):
        text = format(value, fmt)
        if len(text) <= width - 1:
            break
    return f"{text:>{width}}"


def format_pose_bounds(pb: PoseBounds) -> str:
    """Human-readable nominal pose and extent table (mm and degrees)."""
    P = pb.polytope_in_chart
    ext = pb.deviation_extents()
    ang = set(pb.chart(P.chart).angular_axes)
    lines = []
    pos = pb.nominal.position * 1000.0
    lines.append(f"nominal position [mm]: {np.array2string(pos, precision=3, suppress_small=True)}")
    if pb.nominal.rotation.shape == (3, 3):
        from safeplan.pose.rotations import log_so3

        rv = np.degrees(log_so3(pb.nominal.rotation))
        rv_text = np.array2string(rv, precision=3, suppress_small=True)
        lines.append(f"nominal rotation vector [deg]: {rv_text}")
    else:
        th = np.degrees(np.arctan2(pb.nominal.rotation[1, 0], pb.nominal.rotation[0, 0]))
        lines.append(f"nominal rotation [deg]: {th:.3f}")
    lines.append(f"chart: {P.chart}   features: {len(pb.features)}   constraints: {P.m}")
    lines.append(guarantee_line(P))
    lines.append("")
    lines.append(f"{'axis':<8}{'unit':<6}{'min':>12}{'max':>12}")
    for i, name in enumerate(P.axis_names):
        unit, k = ("deg", np.degrees(1.0)) if i in ang else ("mm", 1000.0)
        lo, hi = ext[i]
        slo, shi = table_cell(lo * k), table_cell(hi * k)
        lines.append(f"{name:<8}{unit:<6}{slo}{shi}")
    if not P.bounded:
        lines.append("")
        lines.append(
            f"UNBOUNDED: the data leave {P.free_directions.shape[0]} pose direction(s) free:"
        )
        for d in P.free_directions:
            lines.append("  " + np.array2string(d, precision=3, suppress_small=True))
    worst = max(float(np.max(r)) for r in pb.bound_ratios())
    lines.append("")
    lines.append(f"worst weighted residual at the nominal pose: {worst:.3f} (<= 1 fits the bounds)")
    for w in pb.warnings:
        lines.append(f"WARNING: {w}")
    return "\n".join(lines)
