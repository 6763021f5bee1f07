"""TOML input files with errors that point at their line: what the sweep and the
optimisation-problem files share.

``tomllib`` keeps no positions, so :class:`Locator` scans the text for each key and
table header; an error names the file, the line, the table and the field, and says
what to change (``crosswind.toml:12: [wind] speed: must be within [0, 60] m/s``).
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """An input file that cannot be used; the message names file, line and field."""


class Locator:
    """Finds the line of a key in a TOML text, to point errors at it; errors are of ``error_type``."""

    _HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
    _KEY = re.compile(r"""^\s*((?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'))*)\s*=""")

    def __init__(self, text: str, source: str, error_type: type[ConfigError] = ConfigError):
        self.source = source
        self.error_type = error_type
        self._lines: list[tuple[tuple[str, ...], int]] = []  # (full key path, line number)
        table: tuple[str, ...] = ()
        for number, line in enumerate(text.splitlines(), start=1):
            header = self._HEADER.match(line)
            if header:
                table = self._split(header.group(1))
                self._lines.append((table, number))
                continue
            key = self._KEY.match(line)
            if key:
                self._lines.append((table + self._split(key.group(1)), number))

    @staticmethod
    def _split(dotted: str) -> tuple[str, ...]:
        return tuple(part.strip().strip("\"'") for part in dotted.split("."))

    def line(self, path: tuple[str, ...]) -> int | None:
        """The line defining ``path`` or, failing that, its nearest enclosing key or table."""
        best, best_len = None, 0
        for full, number in self._lines:
            n = len(full)
            if n > best_len and path[:n] == full:
                best, best_len = number, n
        return best

    def error(self, path: tuple[str, ...], problem: str) -> ConfigError:
        """An error for the field at ``path`` (table names then key)."""
        line = self.line(path)
        where = f"{self.source}:{line}" if line is not None else self.source
        table, key = ".".join(path[:-1]), path[-1] if path else ""
        field = f"[{table}] {key}" if table else key
        return self.error_type(f"{where}: {field}: {problem}")


def kind_of(value: Any) -> str:
    """What a TOML value is, in words (for messages)."""
    return {str: "text", bool: "true/false", list: "a list", dict: "a table"}.get(type(value), type(value).__name__)


def parse_number(loc: Locator, path: tuple[str, ...], raw: Any, lower: float, upper: float, unit: str, integer: bool = False):
    """A plain number (or whole number) within [lower, upper]."""
    ok = (isinstance(raw, int) if integer else isinstance(raw, (int, float))) and not isinstance(raw, bool)
    if not ok:
        raise loc.error(path, f"must be {'a whole number' if integer else 'a number'}{f' ({unit})' if unit else ''}, got {kind_of(raw)}")
    if not (math.isfinite(raw) and lower <= raw <= upper):
        raise loc.error(path, f"must be within [{lower:g}, {upper:g}]{f' {unit}' if unit else ''}, got {raw!r}")
    return int(raw) if integer else float(raw)


def check_keys(loc: Locator, path: tuple[str, ...], table: Any, allowed: dict | set, what: str) -> dict:
    """``table`` as a dict with only ``allowed`` keys (unknown keys name the allowed ones)."""
    if not isinstance(table, dict):
        raise loc.error(path, f"must be a table, got {kind_of(table)}")
    for key in table:
        if key not in allowed:
            raise loc.error(path + (key,), f"unknown field for {what}; allowed: {', '.join(sorted(allowed))}")
    return table


def loads(text: str, source: str, error_type: type[ConfigError] = ConfigError) -> tuple[dict, Locator]:
    """The TOML document of ``text`` and its :class:`Locator` (``source`` names it in errors)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error_type(f"{source}: not valid TOML: {exc}") from exc
    return raw, Locator(text, source, error_type)


def resolve(path: str | Path, examples_dir: Path, what: str, error_type: type[ConfigError] = ConfigError) -> tuple[str, str]:
    """``(text, source)`` of a file, or of the example shipped in ``examples_dir`` of that name where
    no such file exists (``what``: the kind of file, for messages)."""
    path = Path(path)
    shipped = examples_dir / f"{path.name.removesuffix('.toml')}.toml"
    if not path.exists() and path.parent == Path(".") and shipped.exists():
        path = shipped
    elif not path.exists() and path.parent == Path(".") and path.suffix != ".toml":
        names = ", ".join(sorted(p.stem for p in examples_dir.glob("*.toml")))
        raise error_type(f"{path}: no such {what}, and no shipped example of that name (examples: {names})")
    try:
        return path.read_text(), str(path)
    except OSError as exc:
        raise error_type(f"{path}: cannot read the {what}: {exc.strerror or exc}") from exc
