"""The distance-geometric graph of a robot: points, complete and partial graphs, joint recovery.

A configuration becomes N points in the canonical frame F0 (p0, x, y, q0, p1, q1, ..., pn, qn and,
for an end effector off the last joint axis, r_n); a goal pose becomes the partial graph that
keeps only what is known without solving IK. See :func:`structure` for the layout.
"""

from __future__ import annotations

from ..robots.poses import RIGID_TOL, GoalError
from .build import (
    check_pose,
    concat_batches,
    full_graph,
    partial_graph,
    points,
    problem_graphs,
)
from .recover import joints_from_points
from .structure import BASE, END_EFFECTOR, JOINT, GraphStructure, structure

__all__ = [
    "structure",
    "GraphStructure",
    "points",
    "full_graph",
    "partial_graph",
    "problem_graphs",
    "concat_batches",
    "joints_from_points",
    "check_pose",
    "GoalError",
    "RIGID_TOL",
    "BASE",
    "JOINT",
    "END_EFFECTOR",
]
