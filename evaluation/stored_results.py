"""Find and read the stored results a results folder OUT holds, for `evaluation.tables`.

Layout (what the tools write):
  OUT/segmentation/<name>/summary.json   main model(s), `python -m evaluation.split`
  OUT/ablation/<row>/summary.json        ablation rows and EV-IMO baselines, `evaluation.ablation`
  OUT/<S>/keypoints/{metrics,run}.json   `python -m applications.keypoints` / `evaluation.tracks`
  OUT/<S>/odometry/metrics.json          the odometry application
  OUT/<S>/ground/metrics.json            the ground application
each with its resolved config.yaml. A segmentation summary is identified by its contents, not
its folder name: the data set from its sequence names (or an explicit "dataset" key) and the
ablation row from the checkpoint's training config (architecture, use_mc, use_flow, tam).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from evmoseg.data.evimo import EVIMO_BACKGROUNDS
from evmoseg.errors import DataError

SYNTHETIC, DSEC, EVIMO, UNKNOWN, MIXED = "synthetic", "dsec", "evimo", "unknown", "mixed"
DATASET_NAMES = {
    SYNTHETIC: "synthetic (evmoseg.sim)",
    DSEC: "DSEC",
    EVIMO: "EV-IMO",
    UNKNOWN: "unknown data",
    MIXED: "mixed data sets",
}
_DSEC_NAME = re.compile(r"^(zurich_city|interlaken|thun)_\d{2}_[a-z]$")

ABLATION_ROWS = ("raw", "mc", "mc_of", "mc_of_tam")
BASELINE_ROWS = ("evimo", "evimo_ecn")
_SWITCHES = {  # (use_mc, use_flow, tam) of architecture "ours" -> ablation row
    (False, False, False): "raw",
    (True, False, False): "mc",
    (True, True, False): "mc_of",
    (True, True, True): "mc_of_tam",
}
ROW_KEYS = ("model.use_mc", "model.use_flow", "model.tam", "model.architecture", "cache_inputs")
"""Training-config keys that define an ablation row (allowed to differ between rows; the EV-IMO
baselines train their depth and pose, so they have no frozen inputs to cache)."""

APPS = ("keypoints", "odometry", "ground")
_NOT_SEQUENCES = {"segmentation", "ablation"}


def evimo_background(name: str) -> str | None:
    """The EV-IMO background a sequence name names as a word ("box_seq_00" -> "boxes")."""
    words = set(re.split(r"[^a-z0-9]+", name.lower()))
    for background in EVIMO_BACKGROUNDS:
        if background in words or (background == "boxes" and "box" in words):
            return background
    return None


def dataset_of_sequence(name: str) -> str:
    """synthetic (synth_*, also below a split folder: train/synth_*_v*), dsec (zurich_city_05_a,
    ...), evimo (a background word) or unknown."""
    if name.rsplit("/", 1)[-1].startswith("synth_"):
        return SYNTHETIC
    if _DSEC_NAME.match(name):
        return DSEC
    if evimo_background(name):
        return EVIMO
    return UNKNOWN


def dataset_of(names: Sequence[str]) -> str:
    """The data set of a list of sequences (MIXED when they differ, UNKNOWN when empty)."""
    kinds = {dataset_of_sequence(n) for n in names}
    return kinds.pop() if len(kinds) == 1 else (MIXED if kinds else UNKNOWN)


def finite(value: Any) -> float | None:
    """`value` as a float, or None when it is missing, null or NaN."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def read_json(path: Path) -> dict:
    """A JSON object from `path` (NaN allowed, as json.dump writes it); DataError otherwise."""
    try:
        data = json.loads(path.read_text())
    except OSError as e:
        raise DataError(path, f"cannot read ({e.strerror or e})") from e
    except json.JSONDecodeError as e:
        raise DataError(path, f"not valid JSON ({e})") from e
    if not isinstance(data, dict):
        raise DataError(path, "expected a JSON object")
    return data


def read_yaml(path: Path) -> dict:
    """A resolved config.yaml as a dict; DataError when absent or malformed."""
    if not path.is_file():
        raise DataError(path, "not found (every results folder carries its resolved config)")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise DataError(path, f"not valid YAML ({e})") from e
    if not isinstance(data, dict):
        raise DataError(path, "expected a mapping")
    return data


def ablation_row(model: Mapping[str, Any]) -> str | None:
    """The row a model config is: evimo / evimo_ecn, or raw / mc / mc_of / mc_of_tam for ours;
    None for another switch combination (e.g. flow without MC)."""
    architecture = model.get("architecture", "ours")
    if architecture != "ours":
        return architecture
    switches = tuple(bool(model.get(k, True)) for k in ("use_mc", "use_flow", "tam"))
    return _SWITCHES.get(switches)


@dataclass(frozen=True)
class SegmentationRun:
    """One `evaluation.split` summary: folder, group (segmentation | ablation), the summary,
    its data set and (when its training config is known) its ablation row."""

    folder: Path
    group: str
    summary: dict
    train_config: dict | None
    dataset: str
    row: str | None
    label: str  # how tables refer to the folder: segmentation/<name>, ablation/<row>, "OUT"

    @property
    def name(self) -> str:
        return self.folder.name

    @property
    def sequences(self) -> list[str]:
        return list(self.summary.get("sequences", []))

    @property
    def windows(self) -> int:
        """Windows scored over all sequences."""
        return sum(int(m.get("frames", 0)) for m in self.summary.get("per_sequence", {}).values())

    def metric(self, key: str) -> float | None:
        return finite(self.summary.get(key))

    def comparable(self) -> dict[str, Any]:
        """What must match between rows of one table: the split, its sequences, the scoring
        protocol, the segmentation settings and the training config."""
        per_seq = self.summary.get("per_sequence", {})
        protocol = next(iter(per_seq.values()), {}).get("protocol", {})
        return {
            "split": self.summary.get("split"),
            "sequences": self.sequences,
            "scoring": protocol,
            "segment_config": self.summary.get("segment_config", {}),
            "train_config": self.train_config or {},
        }


SEGMENTATION_IGNORE = (
    "segment_config.device",
    "train_config.out_dir",
    "train_config.init",
    "train_config.device",
    "train_config.data.root",
    "train_config.data.num_workers",
    "train_config.checkpoint_every_steps",
    "train_config.log_every_steps",
    *(f"train_config.{k}" for k in ROW_KEYS),
)
"""Keys rows of one segmentation table may differ in: paths, devices, logging, the row."""

EVALUATION_ONLY = ("train_config*",)
"""For tables listing different models: only split, sequences and protocol must match."""


def read_segmentation_run(folder: Path, group: str, label: str | None = None) -> SegmentationRun:
    """The summary in `folder` (OUT/segmentation/<name> or OUT/ablation/<row>), identified;
    label: how tables name it (default group/<folder name>)."""
    summary = read_json(folder / "summary.json")
    if "sequences" not in summary or "iou" not in summary:
        raise DataError(folder / "summary.json", "not an evaluation.split summary (no iou)")
    train_config = summary.get("train_config")
    if not train_config and (folder / "config.yaml").is_file():
        train_config = read_yaml(folder / "config.yaml")  # evaluation.ablation writes it
    dataset = summary.get("dataset") or dataset_of(summary["sequences"])
    row = ablation_row(train_config.get("model", {})) if train_config else None
    if group == "ablation":
        if row is None:
            raise DataError(
                folder / "summary.json",
                "cannot tell which ablation row this is: no training config with model "
                "architecture/use_mc/use_flow/tam, or an unknown combination",
            )
        if folder.name in ABLATION_ROWS + BASELINE_ROWS and folder.name != row:
            raise DataError(
                folder / "summary.json", f"folder says row {folder.name!r}, its config is {row!r}"
            )
    label = label or f"{group}/{folder.name}"
    return SegmentationRun(folder, group, summary, train_config, dataset, row, label)


def find_segmentation_runs(results: Path) -> list[SegmentationRun]:
    """Every summary under OUT/segmentation/*, OUT/ablation/* and OUT/domains/* (models scored
    on another domain), sorted by group and name; a summary in OUT itself
    (`evaluation.split --out OUT`) counts as a main model.

    Two ablation summaries of the same row on the same data set are ambiguous: DataError.
    """
    runs = []
    if (results / "summary.json").is_file():
        runs.append(read_segmentation_run(results, "segmentation", f"{results.name} (OUT)"))
    for group in ("segmentation", "ablation", "domains"):
        base = results / group
        if base.is_dir():
            runs += [
                read_segmentation_run(d, group)
                for d in sorted(base.iterdir())
                if (d / "summary.json").is_file()
            ]
    seen: dict[tuple[str, str], SegmentationRun] = {}
    for run in runs:
        if run.group != "ablation":
            continue
        other = seen.setdefault((run.dataset, run.row), run)
        if other is not run:
            raise DataError(
                run.folder,
                f"row {run.row!r} on {DATASET_NAMES[run.dataset]} also in {other.folder}: keep one",
            )
    return runs


@dataclass(frozen=True)
class AppRun:
    """One application result OUT/S/<app>: metrics (None when not scored: `missing` says why),
    the resolved config and (keypoints) run.json."""

    app: str
    sequence: str
    folder: Path
    metrics: dict | None
    config: dict
    run: dict | None
    missing: str | None

    @property
    def dataset(self) -> str:
        return dataset_of_sequence(self.sequence)


def _keypoints_config(folder: Path) -> dict:
    from evaluation.tracks import run_config

    return run_config(folder).model_dump(mode="json")


def read_app_run(folder: Path, app: str) -> AppRun:
    """The result of `app` in `folder` (OUT/S/<app>)."""
    config = _keypoints_config(folder) if app == "keypoints" else read_yaml(folder / "config.yaml")
    run = read_json(folder / "run.json") if (folder / "run.json").is_file() else None
    metrics_path = folder / "metrics.json"
    metrics, missing = None, None
    if metrics_path.is_file():
        metrics = read_json(metrics_path)
    elif run and run.get("metrics_skipped"):
        missing = str(run["metrics_skipped"])
    else:
        missing = f"no {metrics_path} (incomplete run)"
    return AppRun(app, folder.parent.name, folder, metrics, config, run, missing)


def find_app_runs(results: Path, app: str) -> list[AppRun]:
    """Every OUT/S/<app> folder, sorted by sequence."""
    if app not in APPS:
        raise ValueError(f"unknown application {app!r} ({', '.join(APPS)})")
    return [
        read_app_run(d / app, app)
        for d in sorted(results.iterdir())
        if d.is_dir() and d.name not in _NOT_SEQUENCES and (d / app).is_dir()
    ]
