"""A synthetic dataset: train/val/test splits of simulated sequences listed in one YAML file.

Generation is resumable: complete sequences (folders under their final name) are skipped; each
sequence is built in a temporary folder and renamed only when complete, so an interrupted run
loses nothing done before it and never leaves a half sequence that looks complete. With several
jobs, the workers die with the command (even one killed with SIGKILL) and never rename a sequence
after it; a rerun removes the staging folders a killed run left.

The YAML lists sequences per split, each with a seed and a profile (and optional overrides,
duration and resolution):
  resolution: [320, 240]
  duration_s: 10
  splits:
    train: [{seq: synth_city_00, profile: city, seed: 0}, ...]
`world: street` (the default) writes DSEC folders OUT/<split>/<seq>; `world: room` writes the
indoor world in an EV-IMO layout (`format`: evimo_npz files or evimo2v2 folders) as
OUT/<profile>/<folder>/<seq>[.npz], the profile being the EV-IMO background and the folder the
split's, named as in the EV-IMO release where it has one (test: eval).
`python -m evmoseg.sim.dataset` is its command.
"""

from __future__ import annotations

import functools
import logging
import os
from multiprocessing import get_context
from pathlib import Path
from typing import Literal

from pydantic import Field, PositiveInt, field_validator, model_validator
from tqdm import tqdm

from evmoseg.cli import exit_with_parent, interrupt_on_sigterm, require_parent
from evmoseg.config import Config, save_config
from evmoseg.data.sequence import SPLITS, check_sequence_name
from evmoseg.errors import ConfigError, SequenceNameError

log = logging.getLogger(__name__)

EVIMO_SPLIT_FOLDERS = {"test": "eval"}  # the EV-IMO release's name of its evaluation files


class SequenceSpec(Config):
    """One sequence of a split."""

    seq: str
    profile: str = "city"
    seed: int = Field(0, ge=0, lt=2**32)
    duration_s: float | None = Field(None, gt=0)  # None: the dataset's duration
    resolution: tuple[PositiveInt, PositiveInt] | None = None  # None: the dataset's
    overrides: list[str] = []

    @field_validator("seq")
    @classmethod
    def _name(cls, seq: str) -> str:
        try:
            return check_sequence_name(seq)
        except SequenceNameError as e:
            raise ValueError(str(e)) from None


class DatasetConfig(Config):
    """Root config of `python -m evmoseg.sim.dataset`: the sequences of each split."""

    resolution: tuple[PositiveInt, PositiveInt] = (320, 240)
    duration_s: float = Field(10.0, gt=0)
    world: Literal["street", "room"] = "street"
    format: Literal["dsec", "evimo_npz", "evimo2v2"] = "dsec"
    splits: dict[str, list[SequenceSpec]] = {}

    @model_validator(mode="after")
    def _format_of_world(self) -> DatasetConfig:
        if (self.world == "street") != (self.format == "dsec"):
            raise ValueError(f"world {self.world} cannot be written as {self.format}")
        worlds = [
            (s.seed, s.profile, s.resolution or self.resolution, tuple(s.overrides))
            for seqs in self.splits.values()
            for s in seqs
        ]
        if len(set(worlds)) != len(worlds):
            raise ValueError(
                "two sequences share a seed, profile, resolution and overrides (they would be "
                "identical)"
            )
        return self

    def target(self, out: Path, split: str, spec: SequenceSpec) -> Path:
        """Where sequence `spec` of `split` goes under `out`."""
        if self.world == "street":
            return out / split / spec.seq
        suffix = ".npz" if self.format == "evimo_npz" else ""
        folder = EVIMO_SPLIT_FOLDERS.get(split, split)
        return out / spec.profile / folder / f"{spec.seq}{suffix}"

    def load_profile(self, spec: SequenceSpec):
        """The resolved sim config of `spec` (a ConfigError for an unknown profile)."""
        if self.world == "street":
            from evmoseg.sim.config import load_profile

            return load_profile(spec.profile, spec.overrides)
        from evmoseg.sim.room_config import load_room_profile

        return load_room_profile(spec.profile, spec.overrides)

    @field_validator("splits")
    @classmethod
    def _check(cls, splits: dict[str, list[SequenceSpec]]) -> dict[str, list[SequenceSpec]]:
        names = [s.seq for seqs in splits.values() for s in seqs]
        if len(set(names)) != len(names):
            raise ValueError("sequence names must be unique across splits")
        for split in splits:
            if split not in SPLITS:
                raise ValueError(f"unknown split {split!r} ({', '.join(SPLITS)})")
        return splits


def generate_dataset(
    out: Path,
    config: DatasetConfig,
    overwrite: bool = False,
    progress: bool = True,
    jobs: int = 1,
) -> list[Path]:
    """Generate every missing sequence of `config` under `out` (`jobs` sequences at a time, one
    process each); returns the written folders."""
    from evmoseg.staging import remove_stale_staging

    specs = [(split, spec) for split, specs in config.splits.items() for spec in specs]
    if not specs:
        raise ConfigError("dataset config lists no sequences")
    for _, spec in specs:  # fail on a bad profile before any work
        config.load_profile(spec)
    todo = []
    for split, spec in specs:
        final = config.target(out, split, spec)
        if final.parent.is_dir():
            for stale in remove_stale_staging(final):
                log.info("%s: removed, the staging folder of a killed run", stale)
        if final.exists() and not overwrite:
            log.info("%s: complete, skipped", final)
        else:
            todo.append((split, spec))
    # longest first, so that with several jobs no long drive is left running alone at the end
    todo.sort(key=lambda item: -(item[1].duration_s or config.duration_s))
    out.mkdir(parents=True, exist_ok=True)
    with tqdm(total=len(todo), desc="sequences", unit="seq", disable=not progress) as bar:
        if jobs <= 1 or len(todo) <= 1:
            for split, spec in todo:
                _generate_one(out, config, split, spec, progress)
                bar.update()
        else:
            # one sequence per process: much of the simulator is Python holding the GIL, so
            # processes use the cores that its threaded parts (shading, ray casts) leave idle.
            # Done, the workers exit on their own; leaving the block otherwise (a failure,
            # Ctrl-C or SIGTERM) terminates them, and SIGTERM makes each of them remove its
            # staging folder. A parent killed outright (SIGKILL) cannot: the kernel then sends
            # its workers SIGTERM (_init_worker), and a worker renames a finished sequence only
            # while its parent lives.
            parent = os.getpid()
            jobs_args = [(out, config, s, p, False, parent) for s, p in todo]
            context = get_context("spawn")
            with context.Pool(jobs, initializer=_init_worker, initargs=(parent,)) as pool:
                for _ in pool.imap_unordered(_generate_job, jobs_args):
                    bar.update()  # the first failure re-raises here
                pool.close()  # idle workers terminated would print SIGTERM's interrupt
                pool.join()
    return [config.target(out, split, spec) for split, spec in todo]


def _init_worker(parent_pid: int) -> None:
    """Pool worker setup: SIGTERM interrupts the job (its staging folder is removed), and the
    worker gets SIGTERM when its parent dies."""
    interrupt_on_sigterm()
    exit_with_parent(parent_pid)


def _generate_job(args: tuple) -> None:
    _generate_one(*args)


def _generate_one(
    out: Path,
    config: DatasetConfig,
    split: str,
    spec: SequenceSpec,
    progress: bool,
    parent_pid: int | None = None,
) -> None:
    """Write one sequence in a staging folder, renamed to OUT/split/seq once complete (in a
    worker: only while its parent `parent_pid` lives)."""
    from evmoseg.staging import staged_directory, staged_file

    final = config.target(out, split, spec)
    duration = spec.duration_s or config.duration_s
    resolution = spec.resolution or config.resolution
    check = None if parent_pid is None else functools.partial(require_parent, parent_pid)
    sim = config.load_profile(spec)
    entry = config.model_copy(update={"splits": {split: [spec]}})
    if config.world == "room":
        from evmoseg.sim.generate_room import generate_room_sequence

        staged = staged_file if config.format == "evimo_npz" else staged_directory
        with staged(final, overwrite=True, before_rename=check) as tmp:
            generate_room_sequence(
                tmp, sim, duration, resolution, spec.seed, config.format, progress
            )
            if config.format == "evimo2v2":
                save_config(entry, tmp / "dataset.yaml")
        return
    from evmoseg.sim.generate import generate_sequence

    with staged_directory(final, overwrite=True, before_rename=check) as tmp:
        generate_sequence(tmp, sim, duration, resolution, spec.seed, progress=progress)
        # which dataset entry made this sequence, next to the resolved sim config
        save_config(entry, tmp / "dataset.yaml")


def only_splits(config: DatasetConfig, splits: list[str], source: str | Path) -> DatasetConfig:
    """`config` restricted to `splits`; a split the config does not list is a ConfigError."""
    unknown = [s for s in splits if s not in config.splits]
    if unknown:
        raise ConfigError(
            f"{source}: no split {', '.join(unknown)} (it lists {', '.join(config.splits)})"
        )
    return config.model_copy(update={"splits": {s: config.splits[s] for s in splits}})
