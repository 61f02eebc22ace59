"""Parsing of JSON values into typed result fields (shared by the result record types).

Every parser raises TypeError or ValueError naming the key when a value has the wrong type, so
that a reader can turn any malformed field into one :class:`~biped_opt.errors.
DamagedResultError`.  JSON null (also how non-finite numbers are written) parses as None.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

PARSE_ERRORS = (TypeError, ValueError)
"""What the parsers of this module raise for a malformed value."""


def mapping(value: Any, what: str) -> Mapping[str, Any]:
    """``value`` if it is a mapping, else TypeError."""
    if not isinstance(value, Mapping):
        raise TypeError(f"{what} is {value!r}; valid: an object")
    return value


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{what} is {value!r}; valid: a number or null")
    return float(value)


def opt_float(data: Mapping[str, Any], key: str) -> float | None:
    """``data[key]`` as a float; None when absent or null."""
    value = data.get(key)
    return None if value is None else _number(value, key)


def opt_int(data: Mapping[str, Any], key: str) -> int | None:
    """``data[key]`` as an int; None when absent or null."""
    value = data.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{key} is {value!r}; valid: an integer or null")
    return int(value)


def opt_bool(data: Mapping[str, Any], key: str) -> bool | None:
    """``data[key]`` as a bool; None when absent or null."""
    value = data.get(key)
    if value is None:
        return None
    if not isinstance(value, bool):
        raise TypeError(f"{key} is {value!r}; valid: true, false or null")
    return value


def opt_str(data: Mapping[str, Any], key: str) -> str | None:
    """``data[key]`` as a str; None when absent or null."""
    value = data.get(key)
    if value is None:
        return None
    if not isinstance(value, str):
        raise TypeError(f"{key} is {value!r}; valid: a string or null")
    return value


def float_list(value: Any, what: str) -> list[float]:
    """A JSON list of numbers (null entries: NaN, how non-finite numbers are written)."""
    if not isinstance(value, list | tuple):
        raise TypeError(f"{what} is {value!r}; valid: a list of numbers")
    return [float("nan") if v is None else _number(v, what) for v in value]


def float_map(value: Any, what: str) -> dict[str, float]:
    """A JSON object of numbers (null values: NaN)."""
    return {
        str(k): float("nan") if v is None else _number(v, f"{what}.{k}")
        for k, v in mapping(value, what).items()
    }
