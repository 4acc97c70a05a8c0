"""Thin adapter around matplotlib (optional extra ``viz``): a headless pyplot or None."""

from __future__ import annotations

import sys

__all__ = ["pyplot"]


def pyplot(what: str = "plots"):
    """``matplotlib.pyplot`` on the file-only Agg backend, or None (with a hint on stderr).

    Args:
        what: what will not be drawn without matplotlib, for the hint.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print(f"matplotlib not installed (pip install 'safeplan[viz]'): no {what}", file=sys.stderr)
        return None
    return plt
