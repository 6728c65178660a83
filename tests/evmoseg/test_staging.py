"""Staging folders: an interrupt during the cleanup of an interrupted write still cleans up."""

from __future__ import annotations

import shutil

import pytest

from evmoseg import staging


def test_a_second_interrupt_while_removing_does_not_leave_the_staging_folder(tmp_path, monkeypatch):
    real_rmtree = shutil.rmtree
    calls = []

    def interrupted_once(path, *args, **kwargs):
        calls.append(path)
        if len(calls) == 1:  # SIGTERM again, in the middle of removing
            real_rmtree(next(path.iterdir()), *args, **kwargs)
            raise KeyboardInterrupt
        return real_rmtree(path, *args, **kwargs)

    final = tmp_path / "seq"
    with pytest.raises(KeyboardInterrupt, match="first"), staging.staged_directory(final) as tmp:
        for name in ("a", "b"):
            (tmp / name).mkdir()
            (tmp / name / "data.bin").write_bytes(b"x" * 100)
        monkeypatch.setattr(staging.shutil, "rmtree", interrupted_once)
        raise KeyboardInterrupt("first")
    assert len(calls) == 2
    assert list(tmp_path.iterdir()) == []  # neither the staging folder nor the final one
