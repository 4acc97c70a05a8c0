"""Pose stage: sensed features -> nominal pose -> pose-constraint polytope -> LP extents."""

from safeplan.pose.charts import Chart, Pose, make_chart
from safeplan.pose.estimate import PoseBounds, compute_pose_bounds
from safeplan.pose.features import Feature
from safeplan.pose.polytope import PosePolytope, RowOrigin
from safeplan.pose.synthetic import box_features

__all__ = [
    "Chart",
    "Feature",
    "Pose",
    "PoseBounds",
    "PosePolytope",
    "RowOrigin",
    "box_features",
    "compute_pose_bounds",
    "make_chart",
]
