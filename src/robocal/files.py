"""Text files: atomic writes, reads and YAML mappings with errors that name the file.

Every robocal writer goes through :func:`atomic_write_text`: it writes a temporary file in the
target folder and renames it, so a failure never leaves a partial output file. A YAML file
format is read with :func:`load_yaml_mapping`, checked with a pydantic model, and the first
schema error reported by :func:`validation_error`.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from robocal.errors import InputError

__all__ = ["atomic_write_text", "field_path", "load_yaml_mapping", "read_text", "validation_error"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename.

    Returns
    -------
    Path
        The written path.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"output folder does not exist: {folder}", source=str(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_text(path: str | os.PathLike[str]) -> str:
    """A UTF-8 text file's content, with an :class:`InputError` naming the file otherwise."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", source=str(path)) from None
    except IsADirectoryError:
        raise InputError("expected a file, got a folder", source=str(path)) from None
    except UnicodeDecodeError:
        raise InputError("expected a UTF-8 text file", source=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror}", source=str(path)) from None


def load_yaml_mapping(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping, with errors that name the file and line."""
    text = read_text(path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or "malformed YAML"
        raise InputError(f"not valid YAML: {problem}", source=str(path), line=line) from None
    if not isinstance(data, dict):
        raise InputError(
            f"expected a YAML mapping (key: value lines), got {type(data).__name__}",
            source=str(path),
        )
    return data


def field_path(loc: tuple[Any, ...]) -> str:
    """A pydantic error location as ``a.b[2].c`` (list indices 0-based)."""
    text = ""
    for item in loc:
        if isinstance(item, int):
            text += f"[{item}]"
        else:
            text += ("." if text else "") + str(item)
    return text


def validation_error(exc: ValidationError, source: str, prefix: str = "") -> InputError:
    """The first pydantic error as an :class:`InputError` naming the field."""
    first = exc.errors()[0]
    name = field_path(tuple(first["loc"]))
    name = f"{prefix}.{name}" if prefix and name else (prefix or name)
    got = first.get("input")
    got_txt = (
        "" if isinstance(got, dict | list) or first["type"] == "missing" else f" (got {got!r})"
    )
    return InputError(f"field '{name}': {first['msg']}{got_txt}", source=source)
