"""Reports of a run: report.md, report.html, figures/ and the README's results block.

* :mod:`bench.report.document`: assembles and writes report.md and report.html
  (``write_report``).
* :mod:`bench.report.html`, :mod:`bench.report.html_figures`: report.html, one
  self-contained page with interactive figures and sortable, filterable tables.
* :mod:`bench.report.sections`: metadata, headline, results, ranking, noise, limitations.
* :mod:`bench.report.validation_section`, :mod:`bench.report.performance_section`.
* :mod:`bench.report.readme`: the README block (``update_readme``).
"""

from __future__ import annotations

from bench.report.document import FIGURES, REPORT, main_cells, write_report
from bench.report.readme import README_END, README_START, readme_block, update_readme

__all__ = [
    "FIGURES",
    "README_END",
    "README_START",
    "REPORT",
    "main_cells",
    "readme_block",
    "update_readme",
    "write_report",
]
