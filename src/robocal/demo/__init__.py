"""The paper's experiment in silico (``robocal demo``): rendered videos → calibrated robot."""

from robocal.demo.paper import PAPER_LINK_NAMES, PAPER_TABLES
from robocal.demo.run import SCENARIOS, DemoResult, DemoScenario, run_demo

__all__ = [
    "PAPER_LINK_NAMES",
    "PAPER_TABLES",
    "SCENARIOS",
    "DemoResult",
    "DemoScenario",
    "run_demo",
]
