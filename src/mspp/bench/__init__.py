"""``mspp bench``: reproduce the paper's Tables 1 and 2 on this machine, measure mspp against
VTK and vispy, and measure what a pass costs the CPU.

- :mod:`~mspp.bench.cases`: what to render (cases, tables, the paper's figures);
- :mod:`~mspp.bench.runner`: rendering and timing them with one :class:`~mspp.Renderer`;
- :mod:`~mspp.bench.overhead`: the CPU cost per pass against a raw moderngl floor
  (``--table overhead``);
- :mod:`~mspp.bench.report` and :mod:`~mspp.bench.plot`: Markdown, CSV and PNG outputs;
- :mod:`~mspp.bench.peers`: other renderers on the same scene (VTK, vispy);
- :mod:`~mspp.bench.cli`: the subcommand.
"""

from .cases import DEFAULT_SLICES, PAPER_TABLES, Case, Table, custom_table, paper_table
from .runner import BenchScene, Measurement, RunOptions, Summary, run_tables

__all__ = [
    "DEFAULT_SLICES",
    "PAPER_TABLES",
    "BenchScene",
    "Case",
    "Measurement",
    "RunOptions",
    "Summary",
    "Table",
    "custom_table",
    "paper_table",
    "run_tables",
]
