"""Parameter selections: names and groups, kept outside the robot object.

A selection is a tuple of parameter names of a :class:`~robocal.model.SerialChain`
(``theta{i}``, ``d{i}``, ``a{i}``, ``alpha{i}``, ``tool_x|y|z``). Groups expand to names:

``lengths``
    every ``d{i}``, ``a{i}`` and tool component whose nominal value is non-zero
    (for the IRB 120: ``d1, a2, a3, d4, d6`` — the paper's l1 … l5 + lh).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from robocal.errors import InputError
from robocal.model.chain import LENGTH_KINDS, SerialChain, parse_parameter_name

__all__ = ["GROUPS", "is_length", "resolve_parameters"]

GROUPS: dict[str, Callable[[SerialChain], tuple[str, ...]]] = {
    "lengths": lambda chain: chain.length_names,
}


def is_length(name: str, n_joints: int) -> bool:
    """Whether ``name`` is a length parameter (mm) rather than an angle."""
    return parse_parameter_name(name, n_joints)[0] in LENGTH_KINDS


def resolve_parameters(chain: SerialChain, spec: str | Sequence[str]) -> tuple[str, ...]:
    """Expand a parameter specification into unique names, in the order given.

    Parameters
    ----------
    chain : SerialChain
        The robot the names refer to.
    spec : str or sequence of str
        A group (``lengths``), a comma-separated list of names and groups, or a sequence.

    Returns
    -------
    tuple of str

    Raises
    ------
    InputError
        On an unknown name or group, or an empty selection.
    """
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    names: list[str] = []
    for raw in items:
        item = raw.strip()
        if not item:
            continue
        expanded = GROUPS[item](chain) if item in GROUPS else (item,)
        for name in expanded:
            try:
                parse_parameter_name(name, chain.n_joints)
            except InputError as exc:
                groups = ", ".join(GROUPS)
                raise InputError(
                    f"{exc.message} (or a group: {groups})", source="--params"
                ) from None
            if name not in names:
                names.append(name)
    if not names:
        raise InputError(f"expected at least one parameter name, got {spec!r}", source="--params")
    return tuple(names)
