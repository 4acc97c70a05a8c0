"""safeplan: collision-safe motion planning under sensed object-pose uncertainty.

Pipeline (one stage per subpackage, data flows one way):
``pose`` (sensed features -> nominal pose -> pose polytope) -> ``margins``
(directional margins, inflated geometry) -> ``collision`` (FCL clearance) ->
``planning`` (Pinocchio + OMPL, certified edges).

Importing ``safeplan`` is cheap: heavy backends are imported by the modules that use them.
"""

from __future__ import annotations

from safeplan.errors import (
    InconsistentDataError,
    InvalidInputError,
    MissingExtraError,
    PlanningError,
    SafeplanError,
    SingularChartError,
    UnboundedError,
)

__version__ = "0.1.0"

__all__ = [
    "InconsistentDataError",
    "InvalidInputError",
    "MissingExtraError",
    "PlanningError",
    "SafeplanError",
    "SingularChartError",
    "UnboundedError",
    "__version__",
]
