"""Sweeps: a grid of episodes run on Ray (or in this process), results kept in a database.

``cellbrain sweep`` and ``cellbrain report`` are the command-line faces of ``run_sweep`` and
``write_report``.
"""

from __future__ import annotations

from .grid import Grid, Run
from .report import write_report
from .runner import SweepResult, Worker, run_sweep
from .store import ResultStore, export_parquet, read_results

__all__ = [
    "Grid",
    "ResultStore",
    "Run",
    "SweepResult",
    "Worker",
    "export_parquet",
    "read_results",
    "run_sweep",
    "write_report",
]
