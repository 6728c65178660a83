"""The Sequence protocol shared by all dataset readers, and the registry that opens them by name.

A Sequence serves events by half-open time window in absolute microseconds, in its event view
(DSEC: rectified camRect0), and describes itself for `python -m evmoseg.data info`. Readers with
more ground truth (frames, masks, depth, LiDAR) expose it as documented attributes of their class.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from evmoseg.errors import DataError, SequenceNameError

if TYPE_CHECKING:
    from evmoseg.data.config import DataConfig
    from evmoseg.events.array import Events


@runtime_checkable
class Sequence(Protocol):
    """One recording: events by time window plus a summary of what ground truth it carries."""

    name: str
    path: Path

    @property
    def resolution(self) -> tuple[int, int]:
        """(width, height) of the view `events()` returns coordinates in."""
        ...

    @property
    def start_us(self) -> int:
        """First microsecond `events()` can serve (inclusive)."""
        ...

    @property
    def end_us(self) -> int:
        """Last microsecond `events()` can serve (exclusive)."""
        ...

    @property
    def num_events(self) -> int:
        """Number of events in the recording."""
        ...

    def events(self, t_start_us: int, t_end_us: int) -> Events:
        """All events with t_start_us <= t < t_end_us; raises WindowError outside the recording."""
        ...

    def summary(self) -> dict[str, Any]:
        """Plain facts for display: duration, event count and rate, calibration, GT found."""
        ...


@dataclass(frozen=True)
class SequenceFormat:
    """A registered on-disk format: how to recognise a candidate path and how to open it;
    `expects` says what it looks for ("needs events/left/events.h5"), for the error on a path
    that no format recognises."""

    name: str
    detect: Callable[[Path], bool]
    open: Callable[[Path, DataConfig], Sequence]
    expects: str = ""


_REGISTRY: dict[str, SequenceFormat] = {}
SPLITS = ("train", "test", "val", "odometry")  # odometry: the synthetic long drives


def _formats() -> dict[str, SequenceFormat]:
    """The registry, the built-in formats first (evmoseg.data.formats, imported on first use so
    that importing evmoseg.data loads no reader)."""
    import evmoseg.data.formats  # noqa: F401  (registers the built-in formats)

    return _REGISTRY


def register_format(fmt: SequenceFormat) -> None:
    """Add a format to the registry (after the built-in ones)."""
    _formats()[fmt.name] = fmt


def registered_formats() -> list[str]:
    return list(_formats())


def is_sequence_pattern(name: str) -> bool:
    """True when a sequence name is a glob pattern (`box/train/*`) standing for several."""
    return any(c in name for c in "*?[")


def check_sequence_name(name: str) -> str:
    """`name` if it is a relative path that stays inside the folder it is joined to
    (`interlaken_00_a`, `box/eval/seq_00`); a SequenceNameError otherwise.

    Every command joins sequence names to its data root and its output folder, so a name with a
    `..` or `.` part, an absolute path or an empty part would read or write outside them.
    """
    if not isinstance(name, str) or not name:
        raise SequenceNameError(f"sequence name {name!r}: must not be empty")
    why = None
    if name.startswith("/"):
        why = "is an absolute path"
    elif "\0" in name:
        why = "contains a NUL character"
    elif any(part in ("", ".", "..") for part in name.split("/")):
        why = "has an empty, '.' or '..' part"
    if why:
        raise SequenceNameError(
            f"sequence name {name!r} {why}; name the sequence relative to the data root "
            "(e.g. interlaken_00_a or box/eval/seq_00), so that it stays inside the data root "
            "and the output folder"
        )
    return name


def candidate_paths(data_root: Path, name: str) -> list[Path]:
    """Where a sequence called `name` may live under `data_root`, in search order (the name
    is checked by check_sequence_name first)."""
    check_sequence_name(name)
    paths = [data_root / split / name for split in SPLITS] + [data_root / name]
    return paths + [data_root / f"{name}.npz"] + [data_root / s / f"{name}.npz" for s in SPLITS]


def detect_format(path: Path) -> SequenceFormat | None:
    """The registered format that recognises `path` (a folder or file), None if none does."""
    return next((fmt for fmt in _formats().values() if fmt.detect(path)), None)


def open_sequence_path(path: str | Path, config: DataConfig | None = None) -> Sequence:
    """Open the sequence at `path` (a folder or file of any registered format)."""
    from evmoseg.data.config import DataConfig

    path = Path(path)
    if not path.exists():
        raise DataError(path, f"does not exist ({', '.join(_formats())})")
    fmt = detect_format(path)
    if fmt is None:
        raise _unknown_format(path)
    return fmt.open(path, config or DataConfig())


def _unknown_format(path: Path) -> DataError:
    """The error for an existing path no format recognises: what each format looks for."""
    expected = ", ".join(f"{fmt.name} {fmt.expects}".strip() for fmt in _formats().values())
    what = "no events file found" if path.is_dir() else "not a sequence file"
    return DataError(path, f"{what}: {expected}")


def open_sequence(
    data_root: str | Path, name: str, config: DataConfig | None = None, live: bool = False
) -> Sequence:
    """Open sequence `name` under `data_root`, finding its split (one of SPLITS) and format.
    live: a DSEC-layout sequence whose events.h5 is still being recorded (`DsecSequence`)."""
    from evmoseg.data.config import DataConfig

    config = config or DataConfig()
    data_root = Path(data_root)
    if not data_root.is_dir():
        raise DataError(data_root, "data root does not exist (set --data-root or EVMOSEG_DATA)")
    found = [p for p in candidate_paths(data_root, name) if p.exists()]
    for path in found:
        fmt = detect_format(path)
        if fmt is not None and live:
            from evmoseg.data.dsec.sequence import DsecSequence

            if fmt.name != "dsec":
                raise DataError(path, "a live recording must be in the DSEC layout")
            return DsecSequence(path, config, live=True)
        if fmt is not None:
            return fmt.open(path, config)
    if found:
        raise _unknown_format(found[0])
    raise DataError(
        data_root, f"no sequence {name!r} (looked in {', '.join(SPLITS)} and the root itself)"
    )
