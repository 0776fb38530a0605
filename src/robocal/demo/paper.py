"""The paper's published figures, printed beside robocal's (Tables 2–4, §3)."""

from __future__ import annotations

__all__ = ["PAPER_CONDITION_NUMBERS", "PAPER_LINK_NAMES", "PAPER_TABLES", "PAPER_VALIDATION"]

#: The paper's published values (mm) for d1, a2, a3, d4, d6 (l1, l2, l3, l4, l5 + lh).
PAPER_TABLES: dict[str, dict[str, list[float]]] = {
    "table2": {
        "manual": [289.7964, 270.7448, 69.9620, 302.5973, 224.3394],
        "automatic": [289.9840, 270.1027, 69.8843, 302.3615, 224.3323],
    },
    "table3": {"automatic": [290.0406, 269.6773, 69.9104, 302.0298, 224.2168]},
    "table4": {"automatic": [290.426, 270.050, 69.9875, 302.3841, 224.5037]},
}
PAPER_LINK_NAMES = ("L1", "L2", "L3", "L4", "L5+Lh")
#: Condition numbers of eq. (7) the paper reports for its trajectories.
PAPER_CONDITION_NUMBERS = {"xz": 9.7, "yz": 14.0}
#: Relative errors (%) the paper reports.
PAPER_VALIDATION = {
    "table2": {"manual": 0.103, "automatic": 0.0932},
    "table3": {"manual": 0.0888, "automatic": 0.0793},
    "table4": {"automatic": 1.44},
}
