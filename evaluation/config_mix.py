"""Refuse to tabulate together results produced under different configs.

Configs are compared as flattened dotted keys (`optim.epochs`), minus the keys a table may let
differ (paths, devices, the row's own ablation switches) given as fnmatch patterns. A difference
is a DataError naming both results folders and the keys, unless mixing is allowed, in which
case it becomes a note for the table.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from evmoseg.errors import DataError

_MISSING = "<absent>"


def flatten(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"a": {"b": 1}, "c": [1, 2]} -> {"a.b": 1, "c": (1, 2)}; lists become tuples."""
    flat: dict[str, Any] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = tuple(value) if isinstance(value, list) else value
    return flat


def _ignored(key: str, ignore: Sequence[str]) -> bool:
    return any(fnmatchcase(key, pattern) for pattern in ignore)


def config_differences(
    a: Mapping[str, Any], b: Mapping[str, Any], ignore: Sequence[str] = ()
) -> dict[str, tuple[Any, Any]]:
    """{dotted key: (value in a, value in b)} for every key that differs and is not ignored."""
    fa, fb = flatten(a), flatten(b)
    diffs = {}
    for key in sorted(set(fa) | set(fb)):
        if _ignored(key, ignore):
            continue
        va, vb = fa.get(key, _MISSING), fb.get(key, _MISSING)
        if va != vb:  # by value: 1 and 1.0 are the same setting
            diffs[key] = (va, vb)
    return diffs


def _describe(diffs: dict[str, tuple[Any, Any]], limit: int = 6) -> str:
    items = [f"{k}: {va!r} vs {vb!r}" for k, (va, vb) in list(diffs.items())[:limit]]
    more = len(diffs) - limit
    return "; ".join(items) + (f"; and {more} more" if more > 0 else "")


def check_same_config(
    what: str,
    runs: Sequence[tuple[Path, Mapping[str, Any]]],
    ignore: Sequence[str] = (),
    allow_mixed: bool = False,
) -> list[str]:
    """Check that every (folder, config) of `runs` matches the first one.

    what: the table, for the message. Returns notes describing the differences when
    `allow_mixed` (empty when all match); raises DataError naming both folders otherwise.
    """
    notes = []
    if not runs:
        return notes
    ref_dir, ref = runs[0]
    for folder, config in runs[1:]:
        diffs = config_differences(ref, config, ignore)
        if not diffs:
            continue
        if not allow_mixed:
            raise DataError(
                folder,
                f"{what}: config differs from {ref_dir} in {_describe(diffs)} "
                "(rerun with one config, or pass --allow-mixed-configs to tabulate them together)",
            )
        notes.append(f"MIXED CONFIGS (allowed): {folder} vs {ref_dir}: {_describe(diffs)}")
    return notes
