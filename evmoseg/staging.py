"""Complete-or-absent sequence folders: build in a hidden temporary folder, rename when done.

The temporary folder `.<name>.<pid>.<random>.tmp` carries the id of the process writing it, so
that a later run can tell the staging folders of a killed run (their process is gone) from those
of a run still at work, and remove only the former.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from evmoseg.errors import EvmosegError
from evmoseg.io import umask


class OutputExistsError(EvmosegError):
    """The target sequence folder exists and overwriting was not asked for."""


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_staging(final: Path) -> list[Path]:
    """Remove the staging folders of `final` whose writing process is gone (a killed run);
    returns them. Staging folders of live processes and anything else are left alone."""
    final = Path(final)
    pattern = re.compile(rf"\.{re.escape(final.name)}\.(\d+)\.[^.]+\.tmp")
    removed = []
    for path in final.parent.iterdir():
        match = pattern.fullmatch(path.name)
        if match and path.is_dir() and not _process_alive(int(match.group(1))):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def _staging_folder(final: Path, overwrite: bool) -> Path:
    """A new staging folder next to `final` (after removing those of killed runs)."""
    if final.exists() and not overwrite:
        raise OutputExistsError(f"{final}: already exists (use --overwrite to replace it)")
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_staging(final)
    prefix = f".{final.name}.{os.getpid()}."
    tmp = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=final.parent))
    os.chmod(tmp, 0o777 & ~umask())  # mkdtemp makes it private; the sequence should not be
    return tmp


def _remove(tmp: Path) -> None:
    """Remove a staging folder, retrying: a thread of the writer may still add files, and an
    interrupt while it is removed (SIGTERM again, a second Ctrl-C) must not leave it half
    removed; the interrupt being handled is re-raised by the caller."""
    for _ in range(5):
        try:
            shutil.rmtree(tmp, ignore_errors=True)
            if not tmp.exists():
                return
            time.sleep(0.1)
        except KeyboardInterrupt:
            continue


@contextlib.contextmanager
def staged_directory(
    final: Path, overwrite: bool = False, before_rename: Callable[[], None] | None = None
) -> Iterator[Path]:
    """Yield a temporary folder next to `final`; on success it replaces `final` atomically.

    A failure (including a full disk or an interrupt) removes the temporary folder, so a
    sequence folder under its final name is always complete. Staging folders left by killed
    runs start with '.' (never mistaken for sequences) and are removed here first.
    `before_rename` runs just before the rename and may raise to drop the result (a worker
    whose parent died).
    """
    tmp = _staging_folder(Path(final), overwrite)
    try:
        yield tmp
        if before_rename is not None:
            before_rename()
        if final.exists():
            old = final.with_name(f".{final.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(final, old)
            os.replace(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, final)
    except BaseException:
        _remove(tmp)
        raise


@contextlib.contextmanager
def staged_file(
    final: Path, overwrite: bool = False, before_rename: Callable[[], None] | None = None
) -> Iterator[Path]:
    """Yield a path in a staging folder next to `final`: the file written there replaces `final`
    atomically on success; the staging folder goes either way (as in `staged_directory`)."""
    final = Path(final)
    tmp = _staging_folder(final, overwrite)
    try:
        yield tmp / final.name
        if before_rename is not None:
            before_rename()
        os.replace(tmp / final.name, final)
    finally:
        _remove(tmp)
