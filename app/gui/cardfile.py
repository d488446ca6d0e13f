"""Write a material card back to TOML (the standard library reads TOML but does not write it).

The writer covers what cards hold: tables, inline tables of scalars, strings, numbers, booleans
and (nested) lists. `dumps(tomllib.loads(text))` reads back equal to the original dict.
"""
from __future__ import annotations

import json
import math
import re
from datetime import datetime, timezone

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k, ensure_ascii=False)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise ValueError(f"cannot write {type(v).__name__} value {v!r} to a material card")


def _is_section(v, depth: int) -> bool:
    """Top-level tables and dicts holding dicts become [sections]; deeper dicts of scalars stay
    inline tables ({ value = ..., source = ... })."""
    return isinstance(v, dict) and (depth <= 1 or any(isinstance(x, dict) for x in v.values()))


def _emit(path: list[str], table: dict, out: list[str]) -> None:
    depth = len(path) + 1
    plain = [(k, v) for k, v in table.items() if not _is_section(v, depth)]
    sections = [(k, v) for k, v in table.items() if _is_section(v, depth)]
    if path and (plain or not sections):
        out.append("")
        out.append("[" + ".".join(_key(p) for p in path) + "]")
    for k, v in plain:
        out.append(f"{_key(k)} = {_value(v)}")
    for k, v in sections:
        _emit(path + [k], v, out)


def dumps(card: dict, header: str | None = None) -> str:
    out: list[str] = []
    if header:
        out += [f"# {line}" if line else "#" for line in header.splitlines()]
    _emit([], card, out)
    return "\n".join(out).lstrip("\n") + "\n"


def card_with_pairs(card: dict, pairs: dict[tuple[str, str], dict[str, float]], contact_set: str = "calibrated",
                    note: str = "") -> dict:
    """A copy of `card` whose [contact_set] table holds `pairs` ({(a, b): {parameter: value}})."""
    out = {k: v for k, v in card.items()}
    old = card.get(contact_set, {})
    table = {k: v for k, v in old.items() if not isinstance(v, dict)}
    if note:
        table["source"] = note
    spelled = {tuple(sorted(k.split("-", 1))): k for k, v in old.items() if isinstance(v, dict) and "-" in k}
    for (a, b), values in pairs.items():
        table[spelled.get(tuple(sorted((a, b))), f"{a}-{b}")] = {k: float(v) for k, v in values.items()}
    out[contact_set] = table
    return out


def utc_stamp() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def saved_header(source: str) -> str:
    return f"Material card saved by the reposelab GUI on {utc_stamp()}.\nStarted from: {source}"
