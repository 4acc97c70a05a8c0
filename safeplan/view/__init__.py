"""3-D views of the nominal object, the region the data allow it in, and the path.

What only safeplan knows, drawn: the object at its nominal pose, the swept hull (every
pose the sensed data allow), the path and where it comes closest.

A view is a :class:`~safeplan.view.model.ViewScene` (plain numpy values), made by
:func:`task_view` (a task, its plan) or :func:`scenario_view` (a sensing scenario and,
optionally, a scene), and written by :func:`write_html` as one self-contained HTML
page (meshcat's bundled three.js viewer inlined: opens offline, no server). Writing
needs the optional extra ``view`` (``pip install 'safeplan[view]'``); building the
view does not. Colours: :data:`~safeplan.view.palette.PALETTE`, one for all views.

Example (the hook's users)::

    from safeplan.io import load_task
    from safeplan.pipeline import run_task
    from safeplan.view import write_html

    run = run_task(load_task("task.yaml"))
    write_html("plan.html", run)          # or a Task, or a ViewScene
"""

from __future__ import annotations

import os

from safeplan.view.build import scenario_view, task_view
from safeplan.view.model import ViewEntry, ViewPart, ViewScene
from safeplan.view.palette import PALETTE

__all__ = [
    "PALETTE",
    "ViewEntry",
    "ViewPart",
    "ViewScene",
    "html_text",
    "scenario_view",
    "task_view",
    "write_html",
]


def _as_scene(subject, **kwargs) -> ViewScene:
    from safeplan.io.task import Task
    from safeplan.pipeline import TaskRun

    if isinstance(subject, ViewScene):
        return subject
    if isinstance(subject, TaskRun):
        return task_view(subject.task, subject, **kwargs)
    if isinstance(subject, Task):
        return task_view(subject, **kwargs)
    from safeplan.errors import InvalidInputError

    raise InvalidInputError(
        f"expected a ViewScene, a Task or a TaskRun, got {type(subject).__name__}",
        where="write_html(subject)",
    )


def html_text(subject, **kwargs) -> str:
    """The HTML page of a view (see :func:`write_html`), as text."""
    from safeplan.adapters.meshcat_ import render_html

    return render_html(_as_scene(subject, **kwargs), PALETTE)


def write_html(out: str | os.PathLike, subject, **kwargs) -> str:
    """Write the view of ``subject`` as a self-contained HTML file.

    Args:
        out: the file to write (replaced atomically: a failed write leaves the old one).
        subject: a :class:`ViewScene`, a :class:`~safeplan.io.Task` (robot at its
            start, or animated along ``path=``) or a :class:`~safeplan.pipeline.TaskRun`
            (animated along its plan).
        **kwargs: passed to :func:`task_view` for a task or a run (``path``,
            ``inflation``, ``title``, ``certified_min_m``).

    Returns:
        ``out`` as a string.

    Raises:
        MissingExtraError: meshcat (extra ``view``) is not installed.
        OutputError: ``out`` cannot be written.
    """
    from safeplan.io.files import write_atomic

    text = html_text(subject, **kwargs)
    write_atomic(out, text)
    return str(out)
