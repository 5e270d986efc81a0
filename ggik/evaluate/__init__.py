"""Evaluation: the paper's Table I / Table II protocol, diversity, test ELBO and reports.

``python -m ggik.evaluate ckpt=PATH`` runs it from the command line; the functions here do the
same from Python::

    from ggik.data import ProblemSet, load_robots
    from ggik.evaluate import evaluate, table_i_markdown
    problems = ProblemSet(load_robots(ggik.list_robots()), 400, seed=0, split="test")
    results = evaluate(ggik.IKSolver.from_checkpoint(path), problems)
    print(table_i_markdown(results))
"""

from __future__ import annotations

from .protocol import (
    PAPER_TABLE_I,
    PAPER_TABLE_II,
    STATS,
    RobotResult,
    count_distinct,
    evaluate,
    evaluate_robot,
    mean_pairwise_distance,
    per_problem_stats,
    protocol_name,
    ranked_protocol,
    summarize,
    test_elbo,
    wrapped_distances,
)
from .report import table_i_markdown, table_i_rows, table_ii_markdown, table_ii_rows

__all__ = [
    "PAPER_TABLE_I",
    "PAPER_TABLE_II",
    "STATS",
    "RobotResult",
    "count_distinct",
    "evaluate",
    "evaluate_robot",
    "mean_pairwise_distance",
    "per_problem_stats",
    "protocol_name",
    "ranked_protocol",
    "summarize",
    "table_i_markdown",
    "table_i_rows",
    "table_ii_markdown",
    "table_ii_rows",
    "test_elbo",
    "wrapped_distances",
]
