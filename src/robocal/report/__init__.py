"""Reports: matplotlib figures (:mod:`~robocal.report.plots`) and a self-contained HTML page
with a Markdown twin (:mod:`~robocal.report.document`)."""

from robocal.report.document import Figure, Report, Section, TableBlock, Text, write_report

__all__ = ["Figure", "Report", "Section", "TableBlock", "Text", "write_report"]
