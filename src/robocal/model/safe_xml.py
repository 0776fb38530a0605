"""Safe XML reading for robot descriptions (defusedxml): no DTD, entities or external
references, and a size limit.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from robocal.errors import InputError

__all__ = ["MAX_FILE_BYTES", "parse_xml", "read_xml_file"]

#: Largest robot description file read — bytes.
MAX_FILE_BYTES = 20_000_000


def parse_xml(text: str, source: str) -> ET.Element:
    """Parse XML text safely (defusedxml): no DTD, no entities, no external references.

    Parameters
    ----------
    text : str
        The document.
    source : str
        File name used in error messages.

    Returns
    -------
    xml.etree.ElementTree.Element
        The root element (comments dropped).

    Raises
    ------
    InputError
        Malformed XML, or a DTD / entity declaration / external reference.
    """
    try:
        return SafeET.fromstring(text, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as exc:
        raise InputError(
            f"refused XML with a DTD, entity declaration or external reference "
            f"({type(exc).__name__}): a URDF needs none of them",
            source=source,
        ) from None
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise InputError(f"not well-formed XML: {exc}", source=source, line=line) from None


def read_xml_file(path: str | Path) -> ET.Element:
    """Read and safely parse an XML file (at most :data:`MAX_FILE_BYTES`).

    Raises
    ------
    InputError
        Missing, unreadable, too large, not UTF-8 or not safe, well-formed XML.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if not p.is_file():
            raise InputError("expected a file, got a folder", source=str(path))
        if size > MAX_FILE_BYTES:
            raise InputError(
                f"file too large for a robot description: {size} bytes (at most {MAX_FILE_BYTES})",
                source=str(path),
            )
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", source=str(path)) from None
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror}", source=str(path)) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError("expected a UTF-8 XML file", source=str(path)) from None
    return parse_xml(text, str(path))
