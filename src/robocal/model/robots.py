"""Built-in robots, from their published Denavit–Hartenberg tables.

Each entry cites its source. Tables are written here in the file units (mm, degrees) and
converted once, so they read exactly like the published tables.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robocal.errors import RobotModelError
from robocal.model.chain import Convention, SerialChain

__all__ = ["BUILTIN_ROBOTS", "builtin_robot", "builtin_robot_names"]


def _table(
    rows: list[tuple[float, float, float, float, float, float]],
    *,
    name: str,
    source: str,
    convention: Convention = "dh",
    tool: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> SerialChain:
    """Rows of (theta deg, d mm, a mm, alpha deg, min deg, max deg)."""
    t = np.array(rows, dtype=float)
    return SerialChain(
        theta=np.radians(t[:, 0]),
        d=t[:, 1],
        a=t[:, 2],
        alpha=np.radians(t[:, 3]),
        qmin=np.radians(t[:, 4]),
        qmax=np.radians(t[:, 5]),
        tool=tool,
        convention=convention,
        name=name,
        source=source,
    )


_IRB120_SOURCE = (
    "Mejía-Calderón, Romero-Piedrahita, Borrero-Vélez, 'Kinematic calibration of serial robots "
    "using low-cost tools', Table 1 (l1=290, l2=270, l3=70, l4=302, l5+lh=72+152 mm); joint "
    "limits from the ABB IRB 120 product specification"
)


def irb120() -> SerialChain:
    """ABB IRB 120 with the paper's 152 mm tool, standard DH (Table 1).

    At q = 0 the tool point is at (526, 0, 630) mm.
    """
    return _table(
        [
            (0, 290, 0, -90, -165, 165),
            (-90, 0, 270, 0, -110, 110),
            (0, 0, 70, -90, -110, 70),
            (180, 302, 0, -90, -160, 160),
            (0, 0, 0, 90, -120, 120),
            (0, 224, 0, 0, -400, 400),
        ],
        name="abb-irb120",
        source=_IRB120_SOURCE,
    )


def irb120_mdh() -> SerialChain:
    """The same IRB 120 written in modified (Craig) DH: rows hold α_{i-1}, a_{i-1}, θ_i, d_i."""
    return _table(
        [
            (0, 290, 0, 0, -165, 165),
            (-90, 0, 0, -90, -110, 110),
            (0, 0, 270, 0, -110, 70),
            (180, 302, 70, -90, -160, 160),
            (0, 0, 0, -90, -120, 120),
            (0, 224, 0, 90, -400, 400),
        ],
        name="abb-irb120-mdh",
        source=_IRB120_SOURCE + "; rewritten in Craig's modified DH convention",
        convention="mdh",
    )


def ur5() -> SerialChain:
    """Universal Robots UR5 (CB3), standard DH; flange without tool."""
    return _table(
        [
            (0, 89.159, 0, 90, -360, 360),
            (0, 0, -425.0, 0, -360, 360),
            (0, 0, -392.25, 0, -360, 360),
            (0, 109.15, 0, 90, -360, 360),
            (0, 94.65, 0, -90, -360, 360),
            (0, 82.3, 0, 0, -360, 360),
        ],
        name="ur5",
        source=(
            "Universal Robots, 'DH parameters for calculations of kinematics and dynamics' "
            "(UR5, CB3 series), universal-robots.com support article"
        ),
    )


def puma560() -> SerialChain:
    """Unimation PUMA 560, standard DH; flange without tool."""
    return _table(
        [
            (0, 0, 0, 90, -160, 160),
            (0, 0, 431.8, 0, -45, 225),
            (0, 150.05, 20.32, -90, -225, 45),
            (0, 431.8, 0, 90, -110, 170),
            (0, 0, 0, -90, -100, 100),
            (0, 0, 0, 0, -266, 266),
        ],
        name="puma560",
        source=(
            "Corke, 'A Robotics Toolbox for MATLAB', IEEE Robot. Autom. Mag. 3(1), 1996 "
            "(puma560 model, after Armstrong, Khatib & Burdick, ICRA 1986; Corke & "
            "Armstrong-Hélouvry, ICRA 1994)"
        ),
    )


BUILTIN_ROBOTS: dict[str, Callable[[], SerialChain]] = {
    "irb120": irb120,
    "irb120-mdh": irb120_mdh,
    "ur5": ur5,
    "puma560": puma560,
}


def builtin_robot_names() -> tuple[str, ...]:
    """Names accepted by :func:`builtin_robot`."""
    return tuple(BUILTIN_ROBOTS)


def builtin_robot(name: str) -> SerialChain:
    """A built-in robot by name.

    Raises
    ------
    RobotModelError
        If ``name`` is not built in.
    """
    try:
        return BUILTIN_ROBOTS[name]()
    except KeyError:
        raise RobotModelError(
            f"unknown robot '{name}': expected one of {', '.join(BUILTIN_ROBOTS)} or a YAML file"
        ) from None
