"""Reports: matplotlib figures (:mod:`~robocal.report.plots`) and a self-contained HTML page
with a Markdown twin (:mod:`~robocal.report.document`)."""

from robocal.report.document import (
    Definitions,
    Figure,
    Group,
    Report,
    Section,
    TableBlock,
    Text,
    write_report,
)

__all__ = [
    "Definitions",
    "Figure",
    "Group",
    "Report",
    "Section",
    "TableBlock",
    "Text",
    "write_report",
]
