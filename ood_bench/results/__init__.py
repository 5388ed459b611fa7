"""Records -> the paper's tables, with 95% Wilson intervals and the paper's published numbers.

    stats    Wilson interval, exact McNemar test, Newcombe's difference interval
    model    cells, columns, rows and tables; the tables' layout, derived from scenes/suites.yaml
    paper    the paper's numbers (results/paper/*.csv) and the policies' display names
    tables   records -> Tables II, III, I and the paired views
    render   tables -> markdown, LaTeX or CSV

Records are read by ``ood_bench.benchmark.records`` (``load_records``).
"""

from .model import Cell, Column, Row, Table, format_rate, ood_cells
from .paper import Reference, load_paper, published_tables, value_columns
from .render import CSV_COLUMNS, FORMATS, TABLE_IDS, build_tables, latex_escape, render, render_paper, render_tables
from .stats import Z95, difference_interval, mcnemar_exact, wilson_interval
from .tables import GRASP_METRICS, indomain_table, ood_table, paired_indomain_ood, paired_policies, partial_table

__all__ = [
    "CSV_COLUMNS", "FORMATS", "GRASP_METRICS", "TABLE_IDS", "Z95", "Cell", "Column", "Reference", "Row", "Table",
    "build_tables", "difference_interval", "format_rate", "indomain_table", "latex_escape", "load_paper", "mcnemar_exact",
    "ood_cells", "ood_table", "paired_indomain_ood", "paired_policies", "partial_table", "published_tables",
    "render", "render_paper", "render_tables", "value_columns", "wilson_interval",
]
