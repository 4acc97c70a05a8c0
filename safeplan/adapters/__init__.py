"""Thin adapters around third-party APIs (FCL, OMPL, Pinocchio, HiGHS, trimesh).

Nothing outside this package touches those libraries' objects directly, except
through the functions here.
"""

from __future__ import annotations

#: nothing re-exported: import an adapter by name (``from safeplan.adapters import fcl_``),
#: so that only the backend a caller uses gets imported
__all__: list[str] = []
