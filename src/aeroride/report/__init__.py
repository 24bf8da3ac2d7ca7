"""HTML pages and output directories: the analysis report (:mod:`.analysis`), the setup-study
page (:mod:`.study`), all in one shell (:mod:`.html`).

The analysis report's names are importable from here as before (``aeroride.report.write_report``,
``aeroride.report.REPORT_FILES``, ...).
"""

from __future__ import annotations

import importlib

_ANALYSIS_NAMES = (
    "CAPTIONS",
    "CIRCUIT_FIGURES",
    "COMMAND",
    "REPORT_FILES",
    "ReportError",
    "check_target",
    "figure_files",
    "figure_names",
    "output_dir",
    "render_figures",
    "render_html",
    "toml_text",
    "write_report",
)


def __getattr__(name: str):
    """The analysis report's names, loaded on first use: the study and optimise pages (and
    their ``--no-figures`` runs) import this package without matplotlib."""
    if name == "plots":
        return importlib.import_module("aeroride.plots")
    if name in _ANALYSIS_NAMES:
        return getattr(importlib.import_module("aeroride.report.analysis"), name)
    raise AttributeError(f"module 'aeroride.report' has no attribute {name!r}")


__all__ = sorted((*_ANALYSIS_NAMES, "plots"))
