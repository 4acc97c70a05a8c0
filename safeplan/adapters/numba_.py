"""Thin adapter around numba: compile the planning stage's kernels, or say why not.

numba compiles plain numpy-style Python functions to machine code. The planning
stage's kernels (:mod:`safeplan.planning.kernel`) are written once as such
functions; this module is the only one that imports numba. Compiled functions are
cached on disk next to their module (numba's ``cache=True``; numba falls back to its
own cache folder, or ``$NUMBA_CACHE_DIR``, when that is not writable), so the
compilation (a few seconds) happens once per installation, not once per run.

``SAFEPLAN_KERNEL=0`` in the environment turns the kernels off (the numpy path
runs instead): for comparisons, and as a way out should a platform's numba fail.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["available", "borrow", "cached", "jit", "why_unavailable"]

F = TypeVar("F", bound=Callable[..., Any])

_numba: Any
try:
    import numba as _numba
except ImportError as exc:  # pragma: no cover - numba is a dependency
    _numba = None
    _IMPORT_ERROR = f"numba is not installed ({exc})"
else:
    _IMPORT_ERROR = ""


def why_unavailable() -> str:
    """Why the kernels are off (``""`` when they are on)."""
    if os.environ.get("SAFEPLAN_KERNEL", "1").strip() in ("0", "off", "no", "false"):
        return "turned off by SAFEPLAN_KERNEL"
    return _IMPORT_ERROR


def available() -> bool:
    """True when compiled kernels can be used."""
    return not why_unavailable()


def jit(fn: F | None = None, *, inline: bool = False) -> Any:
    """Compile ``fn`` lazily (on its first call), without fast-math, cached on disk.

    ``inline=True`` (as ``@jit(inline=True)``) inlines the function into its compiled
    callers: small helpers then cost no call (nor reference counting of the arrays
    they are passed). Without numba the function is returned as it is (callers check
    :func:`available` first: the plain-Python kernels are correct but far too slow).
    """

    def wrap(f: F) -> F:
        if _numba is None:  # pragma: no cover
            return f
        options: dict[str, Any] = {"cache": True, "fastmath": False, "nogil": True}
        if inline:
            options["inline"] = "always"
        compiled: F = _numba.njit(error_model="numpy", **options)(f)
        return compiled

    return wrap if fn is None else wrap(fn)


def _borrow_python(a: Any) -> Any:
    """Without numba there is no reference counting to skip: ``a`` itself."""
    return a


def _make_borrow() -> Any:
    """The compiled ``borrow``: an array's view with no reference to its memory.

    numba counts the references to every array's memory, with an atomic operation each
    time an array is passed to a compiled function or a view of it is taken; a kernel
    that passes a model of twenty arrays to a helper many times per edge spends a large
    part of its time there. A borrowed view (a null memory-info pointer, which those
    operations skip) costs nothing to pass.
    """
    if _numba is None:  # pragma: no cover
        return _borrow_python
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def borrow_(typingctx: Any, arr: Any) -> Any:
        if not isinstance(arr, types.Array):
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            src = context.make_array(arr)(context, builder, value=args[0])
            out = context.make_array(arr)(context, builder)
            out.data = src.data
            out.shape = src.shape
            out.strides = src.strides
            out.itemsize = src.itemsize
            out.nitems = src.nitems
            out.meminfo = cgutils.get_null_value(src.meminfo.type)
            out.parent = cgutils.get_null_value(src.parent.type)
            return out._getvalue()

        return arr(arr), codegen

    return borrow_


#: ``borrow(a)`` in compiled code: a view of the array ``a`` (same data, shape and
#: strides) that holds no reference to its memory, so that passing it on costs no
#: reference counting. It is valid only while ``a``'s memory is alive: borrow only what
#: outlives every use of the view, such as an entry point's arguments (which the
#: Python caller holds for the whole call), and never return or keep a borrowed view.
borrow = _make_borrow()


def cached(fn: Any) -> bool:
    """True when numba's disk cache holds compiled code for ``fn``, newer than its source.

    A heuristic from numba's cache index file (a stale or foreign entry may still be
    recompiled); False when unknown.
    """
    try:
        index = fn._cache._cache_file._index_path
        source = inspect.getsourcefile(fn.py_func)
        return bool(source) and os.path.getmtime(index) >= os.path.getmtime(str(source))
    except (AttributeError, OSError, TypeError):
        return False
