"""Safe XML parsing and a small xacro expander (the subset robot description files use).

Supported: ``xacro:property`` (``value``, ``default``, ``scope="parent|global"``, block
properties), ``xacro:macro`` with parameters (``p``, ``p:=default``, ``p:=^``, ``p:=^|default``,
block parameters ``*b`` and ``**b``) and its calls ``<xacro:NAME .../>``,
``xacro:insert_block``, ``xacro:if`` / ``xacro:unless``, ``xacro:arg`` with ``$(arg NAME)``,
``${...}`` expressions and ``xacro:include``.

Expressions are evaluated by a tiny evaluator over the parsed syntax tree with a whitelist of
nodes (numbers, strings, property names, ``pi``, arithmetic, comparisons, ``a if c else b``
and a few math functions) — raw text is never handed to :func:`eval`.

Includes (``$(find PKG)/path``, ``package://PKG/path`` or a relative path) are resolved only
inside the folder of the file being read: ``FOLDER/path``, then ``path`` with its leading
folders dropped one by one (so a package laid out flat next to the file works). Nothing is
downloaded. An include that cannot be resolved is skipped with a note; using a macro or a
property it would have defined is then an error that names the include.

Elements that carry no kinematics (``visual``, ``collision``, ``inertial``, ``gazebo``,
``transmission``, ``material``) are dropped unexpanded, so the material macros of an unresolved
``common_materials.xacro`` do not matter.

XML with a DTD (and so any entity declaration) is refused: URDF needs neither.
"""

from __future__ import annotations

import ast
import math
import operator
import re
import shlex
import xml.etree.ElementTree as ET
from collections import ChainMap
from collections.abc import Callable, Mapping, MutableMapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from robocal.errors import InputError

__all__ = [
    "KINEMATICS_IRRELEVANT",
    "MAX_FILE_BYTES",
    "XacroResult",
    "evaluate_expression",
    "expand_xacro",
    "expand_xacro_file",
    "parse_xml",
    "read_xml_file",
    "substitute",
]

XACRO_NAMESPACES: frozenset[str] = frozenset(
    {"http://ros.org/wiki/xacro", "http://www.ros.org/wiki/xacro", "http://wiki.ros.org/xacro"}
)
KINEMATICS_IRRELEVANT: frozenset[str] = frozenset(
    {"visual", "collision", "inertial", "gazebo", "transmission", "material", "ros2_control"}
)
MAX_FILE_BYTES = 20_000_000
_MAX_ELEMENTS = 200_000
_MAX_MACRO_DEPTH = 60
_MAX_INCLUDE_DEPTH = 20
_MAX_EXPRESSION_CHARS = 2_000
_MAX_STRING_CHARS = 100_000
_MAX_POWER = 64
_MAX_INT_BITS = 256
"""Largest integer an expression may produce (bits): ``2**256`` is far beyond any robot."""
_MAX_STEPS = 100_000
"""Syntax-tree nodes evaluated over one expansion (a file's expressions and macro calls)."""
_MAX_LITERAL_DIGITS = 80

Scope = MutableMapping[Any, Any]


# --------------------------------------------------------------------------- safe XML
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


# --------------------------------------------------------------------------- expressions
_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.FloorDiv: operator.floordiv,
    ast.Mod: operator.mod,
    ast.Pow: operator.pow,
}
_COMPARE: dict[type, Callable[[Any, Any], bool]] = {
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
}
_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "radians": math.radians,
    "degrees": math.degrees,
    "sin": math.sin,
    "cos": math.cos,
    "tan": math.tan,
    "asin": math.asin,
    "acos": math.acos,
    "atan": math.atan,
    "atan2": math.atan2,
    "sqrt": math.sqrt,
    "exp": math.exp,
    "log": math.log,
    "fabs": math.fabs,
    "floor": math.floor,
    "ceil": math.ceil,
    "abs": abs,
    "min": min,
    "max": max,
    "round": round,
    "int": int,
    "float": float,
    "bool": bool,
    "str": str,
}
_CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e}


def _short(text: str) -> str:
    """An expression as quoted in messages: at most 80 characters."""
    return text if len(text) <= 80 else text[:77] + "..."


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, str)


class _Evaluator:
    """Walks a parsed expression, allowing only whitelisted nodes."""

    def __init__(self, names: Mapping[Any, Any], text: str, steps: list[int] | None) -> None:
        self.names = names
        self.text = text
        self.steps = steps if steps is not None else [0]

    def fail(self, what: str) -> InputError:
        return InputError(f"in expression '${{{_short(self.text)}}}': {what}")

    def __call__(self, node: ast.AST) -> Any:
        self.steps[0] += 1
        if self.steps[0] > _MAX_STEPS:
            raise self.fail(
                f"more than {_MAX_STEPS} evaluation steps in this file (expected a robot "
                "description, not a computation)"
            )
        value = self.node(node)
        if isinstance(value, int) and value.bit_length() > _MAX_INT_BITS:
            raise self.fail(f"integer larger than 2**{_MAX_INT_BITS}")
        return value

    def node(self, node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return self(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool | int | float | str):
                return node.value
            raise self.fail(f"constant {node.value!r} is not allowed")
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id == "math":
                if node.attr in _CONSTANTS:
                    return _CONSTANTS[node.attr]
                if node.attr in _FUNCTIONS:
                    return _FUNCTIONS[node.attr]
            raise self.fail("attribute access is not allowed (only math.NAME)")
        if isinstance(node, ast.UnaryOp):
            value = self(node.operand)
            if isinstance(node.op, ast.Not):
                return not value
            if not _is_number(value):
                raise self.fail(f"unary minus/plus needs a number, got {value!r}")
            if isinstance(node.op, ast.USub):
                return -value
            if isinstance(node.op, ast.UAdd):
                return +value
            raise self.fail(f"operator {type(node.op).__name__} is not allowed")
        if isinstance(node, ast.BinOp):
            return self.binary(node)
        if isinstance(node, ast.BoolOp):
            result: Any = None
            for item in node.values:
                result = self(item)
                if isinstance(node.op, ast.And) and not result:
                    return result
                if isinstance(node.op, ast.Or) and result:
                    return result
            return result
        if isinstance(node, ast.Compare):
            left = self(node.left)
            for op, right_node in zip(node.ops, node.comparators, strict=True):
                right = self(right_node)
                fn = _COMPARE.get(type(op))
                if fn is None:
                    raise self.fail(f"comparison {type(op).__name__} is not allowed")
                try:
                    ok = fn(left, right)
                except TypeError as exc:
                    raise self.fail(str(exc)) from None
                if not ok:
                    return False
                left = right
            return True
        if isinstance(node, ast.IfExp):
            return self(node.body) if self(node.test) else self(node.orelse)
        if isinstance(node, ast.Call):
            return self.call(node)
        raise self.fail(f"{type(node).__name__} is not allowed")

    def name(self, name: str) -> Any:
        if name in self.names:
            value = self.names[name]
            if isinstance(value, _Block):
                raise self.fail(f"'{name}' is a block property (use xacro:insert_block)")
            return value
        if name in _CONSTANTS:
            return _CONSTANTS[name]
        if name in _FUNCTIONS:
            return _FUNCTIONS[name]
        hint = self.names.get(_MISSING_INCLUDES_KEY)
        extra = f" (it may come from the unresolved include {hint})" if hint else ""
        raise self.fail(f"unknown property '{name}'{extra}")

    def binary(self, node: ast.BinOp) -> Any:
        fn = _BINARY.get(type(node.op))
        if fn is None:
            raise self.fail(f"operator {type(node.op).__name__} is not allowed")
        left, right = self(node.left), self(node.right)
        strings = isinstance(left, str) or isinstance(right, str)
        if strings and not (
            isinstance(node.op, ast.Add) and isinstance(left, str) == isinstance(right, str)
        ):
            raise self.fail(f"cannot apply {type(node.op).__name__} to {left!r} and {right!r}")
        if isinstance(node.op, ast.Pow) and (not _is_number(right) or abs(right) > _MAX_POWER):
            raise self.fail(f"exponent must be a number of at most {_MAX_POWER}, got {right!r}")
        if (
            isinstance(node.op, ast.Pow)
            and isinstance(left, int)
            and isinstance(right, int)
            and abs(left) > 1
            and (abs(left).bit_length() - 1) * abs(right) > _MAX_INT_BITS
        ):
            raise self.fail(f"integer power beyond 2**{_MAX_INT_BITS} (exponent {right})")
        try:
            value = fn(left, right)
        except ZeroDivisionError:
            raise self.fail("division by zero") from None
        except (TypeError, OverflowError, ValueError) as exc:
            raise self.fail(str(exc)) from None
        if isinstance(value, str) and len(value) > _MAX_STRING_CHARS:
            raise self.fail("string result too long")
        if isinstance(value, complex):
            raise self.fail("complex result")
        return value

    def call(self, node: ast.Call) -> Any:
        if node.keywords:
            raise self.fail("keyword arguments are not allowed")
        fn = self(node.func)
        if fn not in _FUNCTIONS.values():
            raise self.fail(f"{fn!r} is not a callable function")
        args = [self(a) for a in node.args]
        if fn is str and args and len(str(args[0])) > _MAX_STRING_CHARS:
            raise self.fail("string result too long")
        try:
            return fn(*args)
        except (TypeError, ValueError, OverflowError) as exc:
            raise self.fail(f"{getattr(fn, '__name__', fn)}: {exc}") from None


def evaluate_expression(text: str, names: Mapping[Any, Any], steps: list[int] | None = None) -> Any:
    """Evaluate one ``${...}`` expression body with a whitelist of syntax nodes.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"radians(90)"`` or ``"prefix + 'link_1'"``.
    names : mapping
        Property values by name.
    steps : list of one int, optional
        Evaluation steps used so far in this file (updated); at most :data:`_MAX_STEPS`.

    Returns
    -------
    int, float, bool or str

    Raises
    ------
    InputError
        Syntax error, a disallowed construct, an unknown name, a failing operation, an
        integer beyond ``2**256`` or too many evaluation steps.
    """
    if len(text) > _MAX_EXPRESSION_CHARS:
        raise InputError(f"expression longer than {_MAX_EXPRESSION_CHARS} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        raise InputError(f"in expression '${{{_short(text)}}}': invalid syntax ({exc})") from None
    try:
        value = _Evaluator(names, text, steps)(tree)
    except RecursionError:
        raise InputError(f"in expression '${{{_short(text)}}}': nested too deeply") from None
    if callable(value):
        raise InputError(f"in expression '${{{_short(text)}}}': a function is not a value")
    if isinstance(value, float) and not math.isfinite(value):
        raise InputError(f"in expression '${{{_short(text)}}}': result is not finite ({value})")
    return value


_MISSING_INCLUDES_KEY = ("__missing_includes__",)
_ARGS_KEY = ("__args__",)


def _literal(value: Any) -> Any:
    """xacro's literal conversion of a property or parameter value."""
    if not isinstance(value, str):
        return value
    text = value.strip()
    if re.fullmatch(r"[+-]?\d+", text):
        return int(text) if len(text) <= _MAX_LITERAL_DIGITS else value
    if re.fullmatch(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", text):
        return float(text)
    if text in ("true", "True"):
        return True
    if text in ("false", "False"):
        return False
    return value


def _to_text(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def substitute(text: str, names: Mapping[Any, Any], steps: list[int] | None = None) -> Any:
    """Replace ``${expr}`` and ``$(arg NAME)`` in an attribute value.

    Parameters
    ----------
    text : str
        Attribute text; ``$${`` stands for a literal ``${``.
    names : mapping
        Property values (and the xacro args under an internal key).
    steps : list of one int, optional
        The file's evaluation-step counter (see :func:`evaluate_expression`).

    Returns
    -------
    object
        The value itself when the whole text is one ``${...}``, otherwise a string.
    """
    if "$" not in text:
        return text
    parts: list[Any] = []
    i = 0
    n = len(text)
    while i < n:
        j = text.find("$", i)
        if j < 0:
            parts.append(text[i:])
            break
        parts.append(text[i:j])
        if text.startswith("$${", j) or text.startswith("$$(", j):
            parts.append(text[j + 1 : j + 3])
            i = j + 3
            continue
        if text.startswith("${", j):
            end = _matching(text, j + 1, "{", "}")
            parts.append(evaluate_expression(text[j + 2 : end], names, steps))
            i = end + 1
            continue
        if text.startswith("$(", j):
            end = _matching(text, j + 1, "(", ")")
            parts.append(_dollar_command(text[j + 2 : end], text, names))
            i = end + 1
            continue
        parts.append("$")
        i = j + 1
    parts = [p for p in parts if not (isinstance(p, str) and p == "")]
    if len(parts) == 1 and not isinstance(parts[0], str):
        return parts[0]
    return "".join(_to_text(p) for p in parts)


def _matching(text: str, start: int, open_ch: str, close_ch: str) -> int:
    depth = 0
    quote = ""
    for k in range(start, len(text)):
        ch = text[k]
        if quote:
            if ch == quote:
                quote = ""
            continue
        if ch in "'\"":
            quote = ch
        elif ch == open_ch:
            depth += 1
        elif ch == close_ch:
            depth -= 1
            if depth == 0:
                return k
    raise InputError(f"unbalanced '{open_ch}' in '{text}'")


def _dollar_command(body: str, text: str, names: Mapping[Any, Any]) -> str:
    words = body.split()
    if len(words) == 2 and words[0] == "arg":
        args = names.get(_ARGS_KEY, {})
        if words[1] not in args:
            raise InputError(f"$(arg {words[1]}) in '{text}': no xacro:arg named '{words[1]}'")
        return str(args[words[1]])
    if len(words) == 2 and words[0] == "find":
        return f"$(find {words[1]})"  # kept literally; resolved by xacro:include only
    raise InputError(
        f"unsupported substitution '$({body})' in '{text}': only $(arg NAME) and "
        f"$(find PKG) in xacro:include are supported"
    )


# --------------------------------------------------------------------------- expander
@dataclass(frozen=True)
class _Block:
    elements: tuple[ET.Element, ...]


@dataclass(frozen=True)
class _Param:
    name: str
    default: str | None
    inherit: bool
    block: str  # "", "*" or "**"


@dataclass(frozen=True)
class _Macro:
    name: str
    params: tuple[_Param, ...]
    body: ET.Element


@dataclass(frozen=True)
class XacroResult:
    """An expanded document.

    Attributes
    ----------
    root : xml.etree.ElementTree.Element
        The ``robot`` element with every xacro element expanded.
    notes : tuple of str
        What was skipped and why (unresolved includes).
    """

    root: ET.Element
    notes: tuple[str, ...]


def _local(tag: Any) -> tuple[bool, str]:
    """(is a xacro element, local name)."""
    if not isinstance(tag, str):
        return False, ""
    if tag.startswith("{"):
        ns, _, name = tag[1:].partition("}")
        return ns in XACRO_NAMESPACES, name
    return False, tag


class _Expander:
    def __init__(self, root_folder: Path | None, source: str, skip: frozenset[str]) -> None:
        self.root_folder = root_folder.resolve() if root_folder is not None else None
        self.source = source
        self.skip = skip
        self.notes: list[str] = []
        self.missing_includes: list[str] = []
        self.count = 0
        self.depth = 0
        self.include_stack: list[Path] = []
        self.steps = [0]

    def error(self, message: str) -> InputError:
        return InputError(message, source=self.source)

    # ---------------------------------------------------------------- element walk
    def children(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        for child in list(elem):
            self.element(child, out, scope, macros)

    def element(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        if not isinstance(elem.tag, str):
            return
        is_xacro, name = _local(elem.tag)
        if not is_xacro:
            if name in self.skip:
                return
            self.count += 1
            if self.count > _MAX_ELEMENTS:
                raise self.error(f"expansion produced more than {_MAX_ELEMENTS} elements")
            new = ET.SubElement(out, elem.tag)
            for key, value in elem.attrib.items():
                new.set(key, _to_text(self.subst(value, scope, f"<{name} {key}=...>")))
            if elem.text and elem.text.strip():
                new.text = _to_text(self.subst(elem.text, scope, f"<{name}> text"))
            self.children(elem, new, scope, macros)
            return
        handler = getattr(self, f"x_{name}", None)
        if handler is not None:
            handler(elem, out, scope, macros)
            return
        macro = macros.get(name)
        if macro is None:
            hint = (
                f" (it may come from the unresolved include {', '.join(self.missing_includes)})"
                if self.missing_includes
                else ""
            )
            raise self.error(f"unknown xacro element or macro 'xacro:{name}'{hint}")
        self.call(macro, elem, out, scope, macros)

    def subst(self, text: str, scope: Scope, where: str) -> Any:
        try:
            return substitute(text, scope, self.steps)
        except InputError as exc:
            raise self.error(f"{where}: {exc.message}") from None

    def attr(self, elem: ET.Element, key: str, what: str) -> str:
        value = elem.get(key)
        if value is None:
            raise self.error(f"{what} needs the attribute '{key}'")
        return value

    # ---------------------------------------------------------------- xacro elements
    def x_property(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        name = self.attr(elem, "name", "xacro:property")
        target = self._scope_target(elem, scope)
        if "value" in elem.attrib:
            value = _literal(self.subst(elem.get("value", ""), scope, f"property '{name}'"))
        elif "default" in elem.attrib:
            if name in scope:
                return
            value = _literal(self.subst(elem.get("default", ""), scope, f"property '{name}'"))
        else:
            value = _Block(tuple(c for c in elem if isinstance(c.tag, str)))
        target[name] = value

    @staticmethod
    def _scope_target(elem: ET.Element, scope: Scope) -> MutableMapping[Any, Any]:
        where = elem.get("scope")
        if isinstance(scope, ChainMap):
            if where == "global":
                return scope.maps[-1]
            if where == "parent" and len(scope.maps) > 1:
                return scope.maps[1]
            return scope.maps[0]
        return scope

    def x_arg(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        name = self.attr(elem, "name", "xacro:arg")
        args = scope.get(_ARGS_KEY)
        if args is None:
            raise self.error("internal: xacro args table missing")
        if name not in args:
            if "default" not in elem.attrib:
                raise self.error(f"xacro:arg '{name}' has no default and was not given")
            args[name] = str(self.subst(elem.get("default", ""), scope, f"arg '{name}'"))

    def x_macro(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        name = self.attr(elem, "name", "xacro:macro")
        if name.startswith("xacro:"):
            name = name[len("xacro:") :]
        try:
            tokens = shlex.split(elem.get("params", ""), posix=True)
        except ValueError as exc:
            raise self.error(f"macro '{name}': cannot parse params ({exc})") from None
        params = []
        for token in tokens:
            block = ""
            if token.startswith("**"):
                block, token = "**", token[2:]
            elif token.startswith("*"):
                block, token = "*", token[1:]
            pname, sep, default = token.partition(":=")
            if not sep:
                pname, sep, default = token.partition("=")
            inherit = False
            dflt: str | None = default if sep else None
            if dflt is not None and dflt.startswith("^"):
                inherit = True
                dflt = dflt[2:] if dflt.startswith("^|") else None
            if not pname.isidentifier():
                raise self.error(f"macro '{name}': bad parameter name '{pname}'")
            params.append(_Param(pname, dflt, inherit, block))
        macros[name] = _Macro(name, tuple(params), elem)

    def call(
        self, macro: _Macro, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope
    ) -> None:
        self.depth += 1
        if self.depth > _MAX_MACRO_DEPTH:
            raise self.error(
                f"macro calls nested deeper than {_MAX_MACRO_DEPTH} (recursive macro "
                f"'{macro.name}'?)"
            )
        known = {p.name for p in macro.params if not p.block}
        unknown = sorted(set(elem.attrib) - known)
        if unknown:
            raise self.error(
                f"macro '{macro.name}' has no parameter '{unknown[0]}' "
                f"(parameters: {', '.join(p.name for p in macro.params) or 'none'})"
            )
        local: dict[Any, Any] = {}
        blocks = [c for c in elem if isinstance(c.tag, str)]
        for p in macro.params:
            if p.block:
                if not blocks:
                    raise self.error(f"macro '{macro.name}' needs a block for '{p.block}{p.name}'")
                first = blocks.pop(0)
                items = (
                    (first,)
                    if p.block == "*"
                    else tuple(c for c in first if isinstance(c.tag, str))
                )
                local[p.name] = _Block(items)
            elif p.name in elem.attrib:
                where = f"call of macro '{macro.name}', parameter '{p.name}'"
                local[p.name] = _literal(self.subst(elem.get(p.name, ""), scope, where))
            elif p.inherit and p.name in scope:
                local[p.name] = scope[p.name]
            elif p.default is not None:
                where = f"default of parameter '{p.name}' of macro '{macro.name}'"
                local[p.name] = _literal(self.subst(p.default, scope, where))
            else:
                raise self.error(f"call of macro '{macro.name}': missing parameter '{p.name}'")
        inner = scope.new_child(local) if isinstance(scope, ChainMap) else ChainMap(local, scope)
        inner_macros = macros.new_child() if isinstance(macros, ChainMap) else ChainMap({}, macros)
        self.children(macro.body, out, inner, inner_macros)
        self.depth -= 1

    def x_insert_block(
        self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope
    ) -> None:
        name = self.attr(elem, "name", "xacro:insert_block")
        block = scope.get(name)
        if not isinstance(block, _Block):
            raise self.error(f"xacro:insert_block: no block named '{name}'")
        for child in block.elements:
            self.element(child, out, scope, macros)

    def _condition(self, elem: ET.Element, scope: Scope, what: str) -> bool:
        value = self.subst(self.attr(elem, "value", what), scope, what)
        value = _literal(value)
        if isinstance(value, bool | int | float):
            return bool(value)
        raise self.error(f"{what}: expected true/false or a number, got {value!r}")

    def x_if(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        if self._condition(elem, scope, "xacro:if"):
            self.children(elem, out, scope, macros)

    def x_unless(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        if not self._condition(elem, scope, "xacro:unless"):
            self.children(elem, out, scope, macros)

    def x_include(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        if "ns" in elem.attrib:
            raise self.error("xacro:include with a namespace ('ns') is not supported")
        raw = self.attr(elem, "filename", "xacro:include")
        filename = str(self.subst(raw, scope, "xacro:include filename"))
        path = self.resolve(filename)
        if path is None:
            folder = self.root_folder if self.root_folder is not None else "(no folder)"
            self.missing_includes.append(filename)
            scope.maps[-1][_MISSING_INCLUDES_KEY] = ", ".join(self.missing_includes)  # type: ignore[attr-defined]
            self.notes.append(
                f"include '{filename}' not found in {folder}: ignored (fine when it only "
                "brings materials or meshes)"
            )
            return
        if path in self.include_stack or len(self.include_stack) >= _MAX_INCLUDE_DEPTH:
            raise self.error(f"xacro:include of '{filename}' is circular or nested too deeply")
        root = read_xml_file(path)
        saved = self.source
        self.include_stack.append(path)
        self.source = str(path)
        try:
            self.children(root, out, scope, macros)
        finally:
            self.include_stack.pop()
            self.source = saved

    def resolve(self, filename: str) -> Path | None:
        if self.root_folder is None:
            return None
        current = self.include_stack[-1].parent if self.include_stack else self.root_folder
        match = re.fullmatch(r"\$\(find [^)\s]+\)/?(.*)|package://[^/]+/?(.*)", filename)
        if match:
            rel = match.group(1) if match.group(1) is not None else match.group(2)
            bases = [self.root_folder]
        else:
            rel = filename
            bases = [current, self.root_folder]
        parts = [p for p in Path(rel).parts if p not in ("", "/")]
        for base in bases:
            for k in range(len(parts)):
                candidate = (base.joinpath(*parts[k:])).resolve()
                if candidate.is_file() and candidate.is_relative_to(self.root_folder):
                    return candidate
        return None

    def x_call(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        raise self.error("xacro:call is not supported")

    def x_element(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        raise self.error("xacro:element is not supported")

    def x_attribute(self, elem: ET.Element, out: ET.Element, scope: Scope, macros: Scope) -> None:
        raise self.error("xacro:attribute is not supported")


def expand_xacro(
    root: ET.Element,
    *,
    folder: str | Path | None = None,
    source: str = "<xml>",
    args: Mapping[str, str] | None = None,
    skip: frozenset[str] = KINEMATICS_IRRELEVANT,
) -> XacroResult:
    """Expand the xacro elements of a parsed document.

    Parameters
    ----------
    root : xml.etree.ElementTree.Element
        The parsed ``robot`` element (see :func:`parse_xml`).
    folder : path-like, optional
        Folder of the file; includes resolve only inside it. ``None``: every include is
        unresolved.
    source : str
        File name for messages.
    args : mapping of str to str, optional
        Values of ``xacro:arg`` arguments.
    skip : frozenset of str
        Element names dropped without expansion (default: the non-kinematic ones).

    Returns
    -------
    XacroResult

    Raises
    ------
    InputError
        An unknown macro, a missing parameter, a bad expression, recursion or too large an
        expansion — naming the file and the element.
    """
    expander = _Expander(Path(folder) if folder is not None else None, source, skip)
    _, name = _local(root.tag)
    out = ET.Element(name or "robot")
    scope: ChainMap[Any, Any] = ChainMap({_ARGS_KEY: dict(args or {})})
    macros: ChainMap[Any, Any] = ChainMap({})
    for key, value in root.attrib.items():
        out.set(key, _to_text(expander.subst(value, scope, f"<{name} {key}=...>")))
    try:
        expander.children(root, out, scope, macros)
    except RecursionError:
        raise InputError("document nested too deeply", source=source) from None
    return XacroResult(out, tuple(expander.notes))


def expand_xacro_file(path: str | Path, *, args: Mapping[str, str] | None = None) -> XacroResult:
    """Read, safely parse and expand a ``.xacro`` (or plain ``.urdf``) file.

    Includes resolve only inside the file's folder.

    Parameters
    ----------
    path : path-like
        The ``.xacro`` or ``.urdf`` file (at most :data:`MAX_FILE_BYTES`).
    args : mapping of str to str, optional
        Values of ``xacro:arg`` arguments.

    Returns
    -------
    XacroResult
        The expanded ``robot`` element and the notes on what was skipped.

    Raises
    ------
    InputError
        The file is missing, unreadable or not safe, well-formed XML, or its expansion fails
        (see :func:`expand_xacro`).
    """
    p = Path(path)
    root = read_xml_file(p)
    return expand_xacro(root, folder=p.parent, source=str(path), args=args)
