"""A study's reports (Tables 1 and 2, figures, summary.md), regenerated from its CSV files.

- statistics: quantiles, Holm's correction and the rank-based tests of Table 1;
- tables: Tables 1 and 2, as frames and as Markdown;
- figures: convergence, final scores, data profiles and the best designs' run figures;
- profiles: data profiles (Moré & Wild 2009) of the runs' best score so far against calls;
- formatting: how weightings, optimizers and scores are named and printed;
- drawing: where the figures are drawn, one after another or side by side on worker processes;
- writer: write_reports, which writes all of them into ``<study>/reports/``.
"""
from ..study.results import EVALUATION_COLUMNS, RUN_COLUMNS
from .figures import convergence_histories
from .profiles import TAUS, data_profiles, hyperparameter_preset, labelled, solve_calls
from .formatting import display_name, markdown_table, weighting_label, weighting_text
from .statistics import ALPHA, holm, quantile
from ..study.reading import OPTIMIZER_ORDER, NotAStudyError, StudyResults, load_study, run_bests
from .tables import TABLE2_PARAMETER_COLUMNS, Table1, table1, table2
from .writer import write_reports

__all__ = [
    "ALPHA",
    "EVALUATION_COLUMNS",
    "OPTIMIZER_ORDER",
    "RUN_COLUMNS",
    "TABLE2_PARAMETER_COLUMNS",
    "NotAStudyError",
    "StudyResults",
    "TAUS",
    "Table1",
    "convergence_histories",
    "data_profiles",
    "display_name",
    "holm",
    "hyperparameter_preset",
    "labelled",
    "load_study",
    "markdown_table",
    "quantile",
    "run_bests",
    "solve_calls",
    "table1",
    "table2",
    "weighting_label",
    "weighting_text",
    "write_reports",
]
