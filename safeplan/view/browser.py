"""Open a written view in headless Chromium: its scene graph, or a screenshot.

For tests, CI and the tutorial's screenshots (``docs/make_screenshots.py``), not for
the views themselves. Chromium (Debian's ``chromium`` package) runs headless with
software WebGL (SwiftShader) on the page's ``file://`` address, so nothing but the
file is loaded. The page's own hooks do the work (see :mod:`safeplan.adapters.meshcat_`):
``#probe`` makes it write its scene-graph paths and a moving node's pose at the first
and the last frame into the DOM, which ``--dump-dom`` prints; ``#t=end`` shows the last
frame for ``--screenshot``.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from safeplan.errors import MissingExtraError, SafeplanError

__all__ = ["chromium", "probe", "screenshot"]

#: the executable names tried, in order
_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: headless with software WebGL; the sandbox needs user namespaces (not as root in CI)
_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--hide-scrollbars",
    "--mute-audio",
    "--no-first-run",
    "--disable-extensions",
)
#: virtual time (ms) the page gets before Chromium dumps or shoots it
_BUDGET_MS = 4000
_TIMEOUT_S = 60.0


def chromium() -> str | None:
    """The path of a Chromium executable, or None."""
    for name in _NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _run(args: list[str]) -> subprocess.CompletedProcess:
    exe = chromium()
    if exe is None:
        raise MissingExtraError(
            "opening a view in a browser (no chromium found: apt-get install chromium)", "view"
        )
    with tempfile.TemporaryDirectory(prefix="safeplan-chromium-") as profile:
        cmd = [exe, *_FLAGS, f"--user-data-dir={profile}", *args]
        try:
            return subprocess.run(
                cmd, capture_output=True, text=True, timeout=_TIMEOUT_S, check=False
            )
        except subprocess.TimeoutExpired as exc:
            raise SafeplanError(f"chromium did not finish in {_TIMEOUT_S:g} s") from exc


def _url(path: str | os.PathLike, fragment: str) -> str:
    return Path(path).resolve().as_uri() + "#" + fragment


def probe(path: str | os.PathLike) -> dict:
    """What the page at ``path`` holds once rendered (the page's ``#probe`` report).

    Returns:
        ``paths`` (every scene-graph path under ``meshcat``), ``frames_rendered``,
        ``calls`` (draw calls of the last frame), ``duration`` (s), ``animation_actions``,
        ``probe_node`` and its world matrix ``pose_first`` / ``pose_last`` (16 numbers,
        column-major; None when the page has no animated node).

    Raises:
        MissingExtraError: no chromium.
        SafeplanError: the page wrote no report.
    """
    res = _run([f"--virtual-time-budget={_BUDGET_MS}", "--dump-dom", _url(path, "probe")])
    m = re.search(r'<pre id="safeplan-probe"[^>]*data-done="1"[^>]*>(.*?)</pre>', res.stdout, re.S)
    if m is None:
        tail = res.stderr.strip().splitlines()[-3:]
        raise SafeplanError(f"the page {path} wrote no probe report; chromium said: {tail}")
    return json.loads(html.unescape(m.group(1)))


def screenshot(
    path: str | os.PathLike,
    png: str | os.PathLike,
    *,
    time: str = "end",
    size: tuple[int, int] = (1100, 720),
) -> Path:
    """A PNG of the page at ``path``, at animation time ``time`` (``"end"`` or seconds).

    Raises:
        MissingExtraError: no chromium.
        SafeplanError: no PNG was written.
    """
    png = Path(png)
    png.unlink(missing_ok=True)
    res = _run(
        [
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={_BUDGET_MS}",
            f"--screenshot={png.resolve()}",
            _url(path, f"t={time}"),
        ]
    )
    if not png.is_file():
        raise SafeplanError(f"chromium wrote no screenshot of {path}: {res.stderr[-300:]}")
    return png
