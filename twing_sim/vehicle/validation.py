"""Typed, path-tracking reading of TOML tables (vehicle, scenario and envelope files).

A :class:`Table` wraps one TOML table and knows where it came from (file and key path, e.g.
``propeller[0].blade``). Its readers check type and range and raise a :class:`ConfigError`
(a ``ValueError``) whose message names the file, the key path, the offending value and what
is allowed::

    twing.toml: propeller[0].blade.c_R[3] = -0.1: out of range; allowed: a number > 0

Call :meth:`Table.allow` first with every key the table may hold: an unknown key (a typo)
is rejected with the list of allowed keys and the closest match. Numbers must be finite
(TOML's ``nan``/``inf`` are rejected); an integer is accepted where a float is expected,
a boolean never is. This module imports only the standard library.
"""

from __future__ import annotations

import csv
import dataclasses
import difflib
import enum
import hashlib
import json
import math
import re
import tomllib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, Literal, NoReturn, overload

__all__ = ["MISSING", "ConfigError", "Table", "content_hash", "describe_range", "load_toml",
           "read_csv_columns", "read_dataclass"]


class _Missing:
    def __repr__(self) -> str:
        return "(missing)"


#: Sentinel for "no default: the key is required" (and the value shown for a missing key).
MISSING: Any = _Missing()


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


class ConfigError(ValueError):
    """A configuration value failed validation.

    Attributes: ``file`` (path as given), ``key`` (dotted key path with list indices),
    ``value`` (the offending value, :data:`MISSING` for a missing key), ``allowed`` (what
    would be accepted, in words) and ``problem`` (what is wrong).
    """

    def __init__(self, file: str, key: str, value: Any, allowed: str, problem: str) -> None:
        self.file = str(file)
        self.key = key
        self.value = value
        self.allowed = allowed
        self.problem = problem
        where = f"{self.file}: {key}" if key else self.file
        super().__init__(f"{where} = {_show(value)}: {problem}; allowed: {allowed}")


def describe_range(
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    what: str = "a number",
) -> str:
    """Words for a range: ``'a number in (0, 1]'``, ``'a number >= 0'``, ``'a number'``."""
    lo, lo_open = (gt, True) if gt is not None else (ge, False)
    hi, hi_open = (lt, True) if lt is not None else (le, False)
    if lo is not None and hi is not None:
        return f"{what} in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{what} {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{what} {'<' if hi_open else '<='} {hi:g}"
    return what


def _in_range(x: float, ge, gt, le, lt) -> bool:
    return not (
        (ge is not None and x < ge)
        or (gt is not None and x <= gt)
        or (le is not None and x > le)
        or (lt is not None and x >= lt)
    )


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


class Table:
    """One TOML table being read, with its file and key path for error messages."""

    def __init__(
        self,
        data: dict[str, Any],
        file: str | Path,
        path: str = "",
        error: type[ConfigError] = ConfigError,
    ) -> None:
        self.data = data
        self.file = str(file)
        self.path = path
        self.error = error

    # -- paths and errors -------------------------------------------------------------
    def key_path(self, key: str | int | None = None) -> str:
        """Dotted path of ``key`` in this table (``int`` keys are list indices)."""
        if key is None:
            return self.path
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str | None, value: Any, allowed: str, problem: str) -> NoReturn:
        """Raise this table's error class for ``key`` (``None``: the table itself)."""
        raise self.error(self.file, self.key_path(key), value, allowed, problem)

    def has(self, key: str) -> bool:
        return key in self.data

    def allow(self, required: Iterable[str], optional: Iterable[str] = ()) -> None:
        """Reject unknown keys (typos), naming the closest allowed key and listing them all.
        Missing required keys are reported by the readers, with the type and range."""
        allowed = tuple(required) + tuple(optional)
        for key in self.data:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                self.fail(key, self.data[key], "one of the keys " + ", ".join(allowed),
                          "unknown key" + hint)

    def _raw(self, key: str, default: Any, allowed: str) -> Any:
        if key in self.data:
            return self.data[key]
        if default is MISSING:
            self.fail(key, MISSING, allowed, "missing key")
        return default

    # -- scalars ----------------------------------------------------------------------
    def number(self, key: str, default: Any = MISSING, *, ge=None, gt=None, le=None, lt=None):
        """A finite float (an int is accepted) within the given bounds."""
        allowed = describe_range(ge, gt, le, lt)
        value = self._raw(key, default, allowed)
        if value is default and key not in self.data:
            return value
        return self.check_number(key, value, ge=ge, gt=gt, le=le, lt=lt)

    def check_number(self, key: str, value: Any, *, ge=None, gt=None, le=None, lt=None, note=""):
        """Validate an already obtained ``value`` as :meth:`number` would; returns a float."""
        allowed = describe_range(ge, gt, le, lt)
        if not _is_number(value):
            self.fail(key, value, allowed, f"wrong type {type(value).__name__}{note}")
        value = float(value)
        if not math.isfinite(value):
            self.fail(key, value, allowed, f"not finite{note}")
        if not _in_range(value, ge, gt, le, lt):
            self.fail(key, value, allowed, f"out of range{note}")
        return value + 0.0  # normalises -0.0 to 0.0

    def integer(self, key: str, default: Any = MISSING, *, ge=None, le=None, choices=None) -> int:
        """A TOML integer within bounds (or one of ``choices``)."""
        if choices is not None:
            allowed = "an integer, one of " + ", ".join(str(c) for c in choices)
        else:
            allowed = describe_range(ge=ge, le=le, what="an integer")
        value = self._raw(key, default, allowed)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, int) or isinstance(value, bool):
            self.fail(key, value, allowed, f"wrong type {type(value).__name__}")
        bad_choice = choices is not None and value not in choices
        if bad_choice or not _in_range(value, ge, None, le, None):
            self.fail(key, value, allowed, "out of range")
        return int(value)

    def string(self, key: str, default: Any = MISSING, *, choices: Sequence[str] | None = None,
               pattern: str | None = None, pattern_words: str = "") -> str:
        """A string, optionally one of ``choices`` or matching a regular expression."""
        if choices is not None:
            allowed = "one of " + ", ".join(repr(c) for c in choices)
        else:
            allowed = f"a string{' ' + pattern_words if pattern_words else ''}"
        value = self._raw(key, default, allowed)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, str):
            self.fail(key, value, allowed, f"wrong type {type(value).__name__}")
        if choices is not None and value not in choices:
            self.fail(key, value, allowed, "not an allowed value")
        if pattern is not None and re.fullmatch(pattern, value) is None:
            self.fail(key, value, allowed, "not an allowed value")
        return value

    def boolean(self, key: str, default: Any = MISSING) -> bool:
        value = self._raw(key, default, "true or false")
        if not isinstance(value, bool):
            self.fail(key, value, "true or false", f"wrong type {type(value).__name__}")
        return value

    # -- arrays -----------------------------------------------------------------------
    def numbers(self, key: str, default: Any = MISSING, *, length: int | None = None,
                min_length: int = 1, ge=None, gt=None, le=None, lt=None,
                increasing: bool = False) -> tuple[float, ...]:
        """An array of finite numbers: length, per-element range, optionally strictly
        increasing. Element errors name the element (``key[i]``)."""
        allowed = self._array_words(length, min_length, ge, gt, le, lt, increasing)
        value = self._raw(key, default, allowed)
        if value is default and key not in self.data:
            return value
        if not isinstance(value, list):
            self.fail(key, value, allowed, f"wrong type {type(value).__name__}, not an array")
        return self.check_numbers(key, value, length=length, min_length=min_length, ge=ge, gt=gt,
                                  le=le, lt=lt, increasing=increasing)

    @staticmethod
    def _array_words(length, min_length, ge, gt, le, lt, increasing) -> str:
        size = f"{length}" if length is not None else f"at least {min_length}"
        order = ", strictly increasing" if increasing else ""
        each = describe_range(ge, gt, le, lt, "each") + order
        return f"an array of {size} numbers" + (f" ({each})" if each != "each" else "")

    def check_numbers(self, key: str, values: Sequence[Any], *, length: int | None = None,
                      min_length: int = 1, ge=None, gt=None, le=None, lt=None,
                      increasing: bool = False,
                      note=lambda i: "") -> tuple[float, ...]:
        """Validate an already obtained sequence as :meth:`numbers` would. ``note(i)`` adds
        text to element ``i``'s message (e.g. the CSV line it came from)."""
        allowed = self._array_words(length, min_length, ge, gt, le, lt, increasing)
        if length is not None and len(values) != length:
            self.fail(key, list(values), allowed, f"wrong length {len(values)}")
        if len(values) < min_length:
            self.fail(key, list(values), allowed, f"too short (length {len(values)})")
        out: list[float] = []
        for i, v in enumerate(values):
            out.append(self.check_number(f"{key}[{i}]", v, ge=ge, gt=gt, le=le, lt=lt,
                                         note=note(i)))
            if increasing and i > 0 and out[i] <= out[i - 1]:
                self.fail(f"{key}[{i}]", out[i], f"a number > {key}[{i - 1}] = {out[i - 1]:g}",
                          f"not strictly increasing{note(i)}")
        return tuple(out)

    @overload
    def vector(self, key: str, default: Any = ..., n: Literal[3] = ...
               ) -> tuple[float, float, float]: ...
    @overload
    def vector(self, key: str, default: Any = ..., n: int = ...) -> tuple[float, ...]: ...

    def vector(self, key: str, default: Any = MISSING, n: int = 3) -> tuple[float, ...]:
        """A fixed-length array of finite numbers (a position, a direction)."""
        return self.numbers(key, default, length=n)

    @overload
    def matrix(self, key: str, rows: int, cols: Literal[3]
               ) -> tuple[tuple[float, float, float], ...]: ...
    @overload
    def matrix(self, key: str, rows: int, cols: int) -> tuple[tuple[float, ...], ...]: ...

    def matrix(self, key: str, rows: int, cols: int) -> tuple[tuple[float, ...], ...]:
        """A ``rows`` x ``cols`` array of arrays of finite numbers."""
        allowed = f"an array of {rows} arrays of {cols} numbers"
        value = self._raw(key, MISSING, allowed)
        if not isinstance(value, list) or len(value) != rows:
            self.fail(key, value, allowed, "wrong shape")
        out = []
        for i, row in enumerate(value):
            if not isinstance(row, list):
                self.fail(f"{key}[{i}]", row, allowed, "wrong shape")
            out.append(self.check_numbers(f"{key}[{i}]", row, length=cols))
        return tuple(out)

    # -- nested tables ----------------------------------------------------------------
    def table(self, key: str, default: Any = MISSING) -> Table | Any:
        """A sub-table; ``default`` (e.g. ``None``) when absent and not required."""
        value = self._raw(key, default, "a table")
        if value is default and key not in self.data:
            return value
        if not isinstance(value, dict):
            self.fail(key, value, "a table", f"wrong type {type(value).__name__}")
        return Table(value, self.file, self.key_path(key), self.error)

    def tables(self, key: str) -> list[Table]:
        """An array of tables (``[[key]]``); empty when absent."""
        value = self.data.get(key, [])
        allowed = f"an array of tables ([[{key}]])"
        if not isinstance(value, list):
            self.fail(key, value, allowed, f"wrong type {type(value).__name__}")
        out = []
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                self.fail(f"{key}[{i}]", item, allowed, f"wrong type {type(item).__name__}")
            out.append(Table(item, self.file, f"{self.key_path(key)}[{i}]", self.error))
        return out


def load_toml(path: str | Path, error: type[ConfigError] = ConfigError) -> Table:
    """Read a TOML file into a root :class:`Table`; unreadable or malformed files raise
    ``error`` naming the file (and TOML's own line/column message)."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise error(str(path), "", str(path), "an existing TOML file", "no such file") from None
    except OSError as exc:
        raise error(str(path), "", str(path), "a readable TOML file", str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise error(str(path), "", "(file content)", "valid TOML", f"TOML syntax error: {exc}"
                    ) from None
    return Table(data, path, "", error)


def read_csv_columns(t: Table, key: str, base: Path, columns: Sequence[str]
                     ) -> tuple[Path, dict[str, list[float]], list[int]]:
    """Read the CSV file named by ``t[key]`` (relative to ``base``): ``#`` comment and blank
    lines skipped, a header line naming exactly ``columns`` (any order), then numbers.
    Returns the file's path, the columns and each data row's line number; errors name
    ``key`` (or ``column[i]``) with the CSV file and line."""
    rel = t.string(key)
    path = Path(rel) if Path(rel).is_absolute() else base / rel
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        t.fail(key, rel, f"a readable CSV file (relative to {base})", f"cannot read {path}: {exc}")
    rows = [(i + 1, line) for i, line in enumerate(text.splitlines())
            if line.strip() and not line.lstrip().startswith("#")]
    want = ",".join(columns)
    if not rows:
        t.fail(key, rel, f"a CSV file with the header {want}", "no header line")
    header = [h.strip() for h in next(csv.reader([rows[0][1]]))]
    if sorted(header) != sorted(columns):
        t.fail(key, rel, f"a header line with the columns {want}",
               f"{path.name} line {rows[0][0]} has columns {header}")
    out: dict[str, list[float]] = {c: [] for c in columns}
    lines: list[int] = []
    for lineno, line in rows[1:]:
        cells = [c.strip() for c in next(csv.reader([line]))]
        if len(cells) != len(header):
            t.fail(key, rel, f"{len(header)} columns on every line",
                   f"{path.name} line {lineno} has {len(cells)}")
        for col, cell in zip(header, cells, strict=True):
            try:
                out[col].append(float(cell))
            except ValueError:
                t.fail(f"{col}[{len(lines)}]", cell, "a number",
                       f"not a number (from {path.name} line {lineno})")
        lines.append(lineno)
    return path, out, lines


def read_dataclass(t: Table | None, cls: type, positive: Callable[[str], bool] = lambda k: False):
    """A dataclass whose fields are all floats with defaults, from a table keyed by the field
    names; absent keys keep the defaults (``t = None``: all defaults). Values must be
    ``> 0`` where ``positive(field_name)``, else ``>= 0``."""
    if t is None:
        return cls()
    keys = tuple(f.name for f in dataclasses.fields(cls))
    t.allow((), keys)
    defaults = cls()
    return cls(**{k: t.number(k, getattr(defaults, k), gt=0.0 if positive(k) else None,
                              ge=None if positive(k) else 0.0) for k in keys})


def _canon(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _canon(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): _canon(v) for k, v in obj.items()}
    if isinstance(obj, enum.Enum):
        return obj.value
    if hasattr(obj, "tolist") and not isinstance(obj, int | float):  # numpy arrays, scalars
        return _canon(obj.tolist())
    if isinstance(obj, list | tuple):
        return [_canon(x) for x in obj]
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return repr(float(obj) + 0.0)  # -0.0 and 0.0 hash alike
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot hash a {type(obj).__name__}")


def content_hash(content: Any) -> str:
    """sha256 of canonical JSON of ``content``: dataclasses as dicts, sorted keys, floats as
    their ``repr`` strings, enums by value, arrays as lists. Independent of how a file spelled
    the values (comments, key order, ``1`` vs ``1.0``) and sensitive to any value."""
    text = json.dumps(_canon(content), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()
