"""Lazy package attributes: a public name's module is imported on first use.

The package roots export their main names without importing the stages behind them
(``import safeplan`` stays light: no FCL, OMPL or Pinocchio until they are needed).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_attributes"]


def lazy_attributes(package: str, homes: Mapping[str, str]) -> Callable[[str], Any]:
    """A module-level ``__getattr__`` for ``package``.

    Args:
        package: the package's ``__name__``.
        homes: public name -> the module that defines it (absolute, or relative to
            ``package`` with a leading dot).

    Returns:
        The function to assign to the package's ``__getattr__``.
    """

    def attribute(name: str) -> Any:
        try:
            module = homes[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        return getattr(importlib.import_module(module, package), name)

    return attribute
