"""Config loading: YAML over defaults, dotted overrides, unknown keys rejected, saved resolved."""

from __future__ import annotations

import importlib
import re

import pytest
import yaml

from evmoseg.config import (
    CONFIG_DIR,
    Config,
    apply_override,
    config_from_data,
    load_config,
    merge_config_data,
    read_config_file,
    save_config,
    with_bases,
)
from evmoseg.data.config import InfoConfig
from evmoseg.errors import ConfigError


def test_defaults_and_overrides(tmp_path):
    cfg = load_config(InfoConfig, overrides=["slicer.window_ms=50", "data.lidar.offset_us=-37"])
    assert cfg.slicer.window_ms == 50 and cfg.data.lidar.offset_us == -37
    assert cfg.data.rectify is True
    path = tmp_path / "partial.yaml"
    path.write_text("data:\n  masks:\n    encoding: kitti_mots\n")
    cfg = load_config(InfoConfig, path, ["data.rectify=false"])
    assert cfg.data.masks.encoding == "kitti_mots" and cfg.data.rectify is False
    assert cfg.data.masks.view == "rectified"  # untouched default


def test_shipped_configs_load():
    for name in ("data.yaml", "dsec_mots.yaml"):
        load_config(InfoConfig, CONFIG_DIR / name)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("slicer.window_msec=50", "slicer.window_msec: Extra inputs are not permitted"),
        ("slicer.window_ms=abc", "slicer.window_ms"),
        ("data.masks.encoding=png", "data.masks.encoding"),
        ("nokey", "expected KEY=VALUE"),
        ("slicer.window_ms.x=1", "is a value, not a section"),
    ],
)
def test_bad_overrides(override, message):
    with pytest.raises(ConfigError, match=message):
        cfg = load_config(InfoConfig, overrides=["slicer.window_ms=5"] + [override])
        del cfg


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="missing.yaml: config file not found"):
        load_config(InfoConfig, tmp_path / "missing.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="list.yaml: top level must be a mapping"):
        load_config(InfoConfig, tmp_path / "list.yaml")
    (tmp_path / "unknown.yaml").write_text("dat: {}\n")
    with pytest.raises(ConfigError, match="unknown.yaml: dat: Extra inputs"):
        load_config(InfoConfig, tmp_path / "unknown.yaml")


def test_frozen_and_saved(tmp_path):
    cfg = load_config(InfoConfig, overrides=["slicer.stride_ms=20"])
    with pytest.raises(Exception, match="frozen"):
        cfg.slicer.window_ms = 3
    save_config(cfg, tmp_path / "out" / "config.yaml")
    saved = yaml.safe_load((tmp_path / "out" / "config.yaml").read_text())
    assert saved["slicer"] == {"window_ms": 100, "stride_ms": 20}
    assert load_config(InfoConfig, tmp_path / "out" / "config.yaml") == cfg


def test_apply_override_parses_yaml_values():
    d: dict = {}
    apply_override(d, "a.b=[1, 2]")
    apply_override(d, "a.c=null")
    apply_override(d, "s=text")
    assert d == {"a": {"b": [1, 2], "c": None}, "s": "text"}


def test_shipped_train_configs_load():
    from evmoseg.train.config import TRAINED_NETS, TrainConfig

    recipes = sorted(p for p in (CONFIG_DIR / "train").iterdir() if p.is_dir())
    assert {p.name for p in recipes} >= {"lite", "paper", "paper_synthetic", "evimo"}
    for recipe in recipes:
        for stage in TRAINED_NETS:  # each recipe: one file per stage, named for it
            cfg = load_config(TrainConfig, recipe / f"{stage}.yaml")
            assert cfg.stage == stage and cfg.out_dir.endswith(f"{recipe.name}/{stage}")
            assert cfg.data.train and set(cfg.data.train).isdisjoint(cfg.data.val)


def test_stages_of_a_variant_agree_on_output_scales():
    """A later stage refuses init checkpoints trained with other output scales: every variant's
    three stage configs must agree on them."""
    from evmoseg.train.config import TrainConfig
    from evmoseg.train.loop import OUTPUT_SCALES

    for variant in sorted(p for p in (CONFIG_DIR / "train").iterdir() if p.is_dir()):
        scales = {
            path.name: tuple(
                getattr(load_config(TrainConfig, path).model, k) for k in OUTPUT_SCALES
            )
            for path in variant.glob("*.yaml")
        }
        assert len(set(scales.values())) == 1, (variant.name, scales)


def test_small_dataset_is_a_subset_of_the_full_one():
    """Same names, profiles and seeds: a machine with the full splits has the small ones too."""
    from evmoseg.sim.synthetic_dataset import DatasetConfig

    full = load_config(DatasetConfig, CONFIG_DIR / "sim/dataset.yaml")
    small = load_config(DatasetConfig, CONFIG_DIR / "sim/dataset_small.yaml")
    assert small.resolution == full.resolution and small.duration_s == full.duration_s
    for split, entries in small.splits.items():
        assert entries and all(e in full.splits[split] for e in entries), split


def test_varied_drives_are_new_worlds_seen_by_other_sensors():
    """dataset_varied.yaml: seeds no split of dataset.yaml uses, overrides the profiles accept,
    sensors from 240x180 to 640x480, and names the varied recipe's training glob matches."""
    from fnmatch import fnmatch

    from evmoseg.sim.config import load_profile
    from evmoseg.sim.synthetic_dataset import DatasetConfig
    from evmoseg.train.config import TrainConfig

    full = load_config(DatasetConfig, CONFIG_DIR / "sim/dataset.yaml")
    varied = load_config(DatasetConfig, CONFIG_DIR / "sim/dataset_varied.yaml")
    (entries,) = varied.splits.values()
    used = {e.seed for split in full.splits.values() for e in split}
    assert not used & {e.seed for e in entries}
    for e in entries:
        load_profile(e.profile, e.overrides)
    widths = {(e.resolution or varied.resolution)[0] for e in entries}
    assert min(widths) == 240 and max(widths) == 640 and len(widths) >= 4
    train = load_config(TrainConfig, CONFIG_DIR / "train/lite/segmentation_varied.yaml").data.train
    (pattern,) = [n for n in train if "*" in n]
    assert all(fnmatch(f"{split}/{e.seq}", pattern) for split in varied.splits for e in entries)
    assert not any(fnmatch(f"{s}/{e.seq}", pattern) for s, es in full.splits.items() for e in es)


def _write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_merge_mappings_key_by_key_lists_and_scalars_replace():
    base = {"a": {"b": 1, "c": [1, 2], "d": {"e": 1}}, "f": 1}
    over = {"a": {"c": [3], "d": {"g": 2}}, "f": {"h": 1}}
    merged = merge_config_data(base, over)
    assert merged == {"a": {"b": 1, "c": [3], "d": {"e": 1, "g": 2}}, "f": {"h": 1}}
    assert base == {"a": {"b": 1, "c": [1, 2], "d": {"e": 1}}, "f": 1}  # inputs untouched


def test_base_chain_and_override_after_base(tmp_path):
    _write(tmp_path / "root.yaml", "data:\n  rectify: false\n  masks: {encoding: binary}\n")
    _write(tmp_path / "sub/mid.yaml", "base: ../root.yaml\nslicer: {window_ms: 50}\n")
    # each base is relative to the file that names it
    leaf = _write(tmp_path / "sub/leaf.yaml", "base: mid.yaml\ndata:\n  masks: {view: raw}\n")
    cfg = load_config(InfoConfig, leaf, ["slicer.window_ms=20"])
    assert cfg.data.rectify is False and cfg.data.masks.encoding == "binary"
    assert cfg.data.masks.view == "raw" and cfg.slicer.window_ms == 20
    assert "base" not in read_config_file(leaf)
    save_config(cfg, tmp_path / "out.yaml")
    saved = yaml.safe_load((tmp_path / "out.yaml").read_text())
    assert "base" not in saved and load_config(InfoConfig, tmp_path / "out.yaml") == cfg


def test_base_list_applies_in_order_and_own_keys_win(tmp_path):
    _write(tmp_path / "a.yaml", "slicer: {window_ms: 10, stride_ms: 5}\n")
    _write(tmp_path / "b.yaml", "slicer: {window_ms: 30}\n")
    path = _write(tmp_path / "c.yaml", "base: [a.yaml, b.yaml]\n")
    assert load_config(InfoConfig, path).slicer.model_dump() == {"window_ms": 30, "stride_ms": 5}
    _write(tmp_path / "d.yaml", "base: [a.yaml, b.yaml]\nslicer: {stride_ms: 7}\n")
    cfg = load_config(InfoConfig, tmp_path / "d.yaml")
    assert cfg.slicer.model_dump() == {"window_ms": 30, "stride_ms": 7}


def test_base_cycle_is_an_error(tmp_path):
    _write(tmp_path / "a.yaml", "base: b.yaml\n")
    _write(tmp_path / "b.yaml", "base: a.yaml\n")
    with pytest.raises(ConfigError, match=r"b\.yaml: base 'a\.yaml' makes a cycle"):
        load_config(InfoConfig, tmp_path / "a.yaml")
    _write(tmp_path / "self.yaml", "base: self.yaml\n")
    with pytest.raises(ConfigError, match=r"self\.yaml: base 'self\.yaml' makes a cycle"):
        load_config(InfoConfig, tmp_path / "self.yaml")


def test_shared_base_is_no_cycle(tmp_path):
    _write(tmp_path / "root.yaml", "slicer: {window_ms: 10}\n")
    _write(tmp_path / "a.yaml", "base: root.yaml\n")
    _write(tmp_path / "b.yaml", "base: root.yaml\ndata: {rectify: false}\n")
    path = _write(tmp_path / "c.yaml", "base: [a.yaml, b.yaml]\n")
    cfg = load_config(InfoConfig, path)
    assert cfg.slicer.window_ms == 10 and cfg.data.rectify is False


def test_bad_bases(tmp_path):
    path = _write(tmp_path / "x.yaml", "base: missing.yaml\n")
    with pytest.raises(ConfigError, match=r"x\.yaml: base 'missing\.yaml' not found"):
        load_config(InfoConfig, path)
    _write(tmp_path / "list.yaml", "- 1\n")
    path = _write(tmp_path / "y.yaml", "base: list.yaml\n")
    with pytest.raises(ConfigError, match=r"list\.yaml: top level must be a mapping"):
        load_config(InfoConfig, path)
    for bad in ("3", "[]", "{a: b.yaml}", "[a.yaml, 1]"):
        path = _write(tmp_path / "z.yaml", f"base: {bad}\n")
        with pytest.raises(ConfigError, match=r"z\.yaml: base must be a file name or a list"):
            load_config(InfoConfig, path)


# Every shipped YAML under configs/ and the config class it loads into (a new file must be added
# here: the tests below fail on a file no pattern names).
SHIPPED_CONFIGS = {
    "train/*/*.yaml": "evmoseg.train.config:TrainConfig",
    "ablation/*.yaml": "evaluation.ablation_rows:AblationConfig",
    "sim/dataset*.yaml": "evmoseg.sim.synthetic_dataset:DatasetConfig",
    "sim/evimo.yaml": "evmoseg.sim.synthetic_dataset:DatasetConfig",
    "sim/profiles/*.yaml": "evmoseg.sim.config:SimConfig",
    "sim/profiles/room/*.yaml": "evmoseg.sim.room_config:RoomSimConfig",
    "data.yaml": "evmoseg.data.config:InfoConfig",
    "dsec_mots.yaml": "evmoseg.data.config:InfoConfig",
    "keypoints.yaml": "applications.keypoints.config:KeypointsConfig",
    "odometry.yaml": "applications.odometry.config:OdometryConfig",
    "ground.yaml": "applications.ground.config:GroundConfig",
}


def _shipped_configs() -> list[tuple[str, type]]:
    """(path relative to configs/, config class) of every YAML under configs/."""
    classes: dict[str, list[str]] = {}
    for pattern, target in SHIPPED_CONFIGS.items():
        for path in CONFIG_DIR.glob(pattern):
            classes.setdefault(path.relative_to(CONFIG_DIR).as_posix(), []).append(target)
    files = sorted(p.relative_to(CONFIG_DIR).as_posix() for p in CONFIG_DIR.rglob("*.y*ml"))
    unmapped = [f for f in files if f not in classes]
    assert not unmapped, f"no config class for {unmapped}: add them to SHIPPED_CONFIGS"
    assert all(len(classes[f]) == 1 for f in files), classes
    shipped = []
    for rel in files:
        module, name = classes[rel][0].split(":")
        shipped.append((rel, getattr(importlib.import_module(module), name)))
    return shipped


def test_every_shipped_config_loads_with_its_class():
    shipped = _shipped_configs()
    assert len(shipped) >= 23
    for rel, model in shipped:
        load_config(model, CONFIG_DIR / rel)


def _leaves(data: dict, prefix: tuple = ()):
    """Dotted paths of the values in nested mappings (a list or an empty mapping is one leaf)."""
    for key, value in data.items():
        if isinstance(value, dict) and value:
            yield from _leaves(value, (*prefix, key))
        else:
            yield (*prefix, key)


def _without(data: dict, path: tuple) -> dict:
    """`data` without the leaf at `path`, and without the mappings that leaves empty."""
    out = dict(data)
    if len(path) > 1:
        out[path[0]] = _without(out[path[0]], path[1:])
    if len(path) == 1 or not out[path[0]]:
        del out[path[0]]
    return out


def test_no_shipped_config_restates_a_default():
    """Each key of a shipped YAML changes its resolved config: it differs from the class default
    (or from what its `base` files set). A key the config needs (no default) counts as changing
    it."""
    redundant = []
    for rel, model in _shipped_configs():
        path = CONFIG_DIR / rel
        own = yaml.safe_load(path.read_text()) or {}
        resolved = load_config(model, path).model_dump(mode="json")
        for leaf in _leaves({k: v for k, v in own.items() if k != "base"}):
            try:
                dropped = config_from_data(model, with_bases(_without(own, leaf), path))
            except ConfigError:
                continue
            if dropped.model_dump(mode="json") == resolved:
                redundant.append(f"{rel}: {'.'.join(leaf)}")
    assert not redundant, "keys restating the default:\n" + "\n".join(redundant)


class _Inner(Config):
    mode: str = "all"
    gap_m: float = 1.5


class _Outer(Config):
    inner: _Inner = _Inner(mode="nearest")
    plain: _Inner = _Inner()


def test_partial_section_keeps_the_default_instance(tmp_path):
    """A section given in part keeps what the root's default instance sets for the rest."""
    cfg = load_config(_Outer, overrides=["inner.gap_m=2", "plain.gap_m=3"])
    assert cfg.inner == _Inner(mode="nearest", gap_m=2) and cfg.plain == _Inner(gap_m=3)
    path = _write(tmp_path / "a.yaml", "inner: {mode: all}\n")
    assert load_config(_Outer, path).inner == _Inner()
    assert load_config(_Outer, _write(tmp_path / "b.yaml", "inner: {}\n")) == _Outer()


@pytest.mark.parametrize(
    ("model", "override", "message"),
    [
        ("evmoseg.data.config:InfoConfig", "slicer.window_ms=0", "greater than 0"),
        ("evmoseg.data.config:InfoConfig", "slicer.stride_ms=-5", "greater than 0"),
        (
            "evmoseg.segmentation.config:SegmentConfig",
            "mask_threshold=1.5",
            "less than or equal to 1",
        ),
        ("evmoseg.segmentation.config:SegmentConfig", "tam_memory=0", "greater than or equal to 1"),
        (
            "evmoseg.segmentation.config:SegmentConfig",
            "oracle_tolerance_us=-1",
            "greater than or equal",
        ),
        ("evmoseg.train.config:TrainConfig", "data.windows.window_ms=0", "greater than 0"),
        ("evmoseg.train.config:TrainConfig", "data.windows.augment.hflip=2", "less than or"),
        ("evmoseg.train.config:TrainConfig", "data.windows.resolution=[0,48]", "greater than 0"),
        ("evmoseg.train.config:TrainConfig", "loss.bce=-1", "greater than or equal to 0"),
        ("evmoseg.train.config:TrainConfig", "optim.max_steps=0", "greater than or equal to 1"),
        ("evmoseg.train.config:TrainConfig", "model.num_bins=0", "greater than or equal to 1"),
        ("evmoseg.train.config:TrainConfig", "seed=-1", "greater than or equal to 0"),
        ("evmoseg.sim.config:SimConfig", "street.turn_prob=1.5", "less than or equal to 1"),
        ("evmoseg.sim.config:SimConfig", "street.cruise_mps=[-1,5]", "greater than or equal"),
        ("evmoseg.sim.config:SimConfig", "camera.frame_rate_hz=0", "greater than 0"),
        ("evmoseg.sim.config:SimConfig", "imu.rate_hz=-1", "greater than 0"),
        ("evmoseg.sim.config:SimConfig", "warmup_s=0", "greater than 0"),
        ("evmoseg.sim.synthetic_dataset:DatasetConfig", "duration_s=0", "greater than 0"),
        ("applications.odometry.config:OdometryConfig", "graph.window_s=0", "greater than 0"),
        ("applications.odometry.config:OdometryConfig", "graph.gap_sigmas=[0,1,1,1,1,1]", "than 0"),
        ("applications.odometry.config:OdometryConfig", "masks.threshold=1", "less than 1"),
        ("applications.ground.config:GroundConfig", "segmentation.sensor_height_m=-1", "than 0"),
        ("applications.keypoints.config:KeypointsConfig", "tracker.max_features=0", "equal to 1"),
    ],
)
def test_out_of_range_values_are_refused_by_the_config(model, override, message):
    module, name = model.split(":")
    cls = getattr(importlib.import_module(module), name)
    with pytest.raises(ConfigError, match=f"--set {re.escape(override)}: .*{message}"):
        load_config(cls, overrides=[override])


def test_a_bad_value_is_blamed_on_where_it_came_from(tmp_path):
    path = tmp_path / "odometry.yaml"
    path.write_text("slicer:\n  window_ms: 50\n")
    with pytest.raises(ConfigError) as e:
        load_config(InfoConfig, path, ["slicer.window_ms=0"])
    assert (
        str(e.value) == "--set slicer.window_ms=0: slicer.window_ms: Input should be greater than 0"
    )
    path.write_text("slicer:\n  window_ms: -50\n")
    with pytest.raises(ConfigError, match=f"^{path}: slicer.window_ms: Input should be greater"):
        load_config(InfoConfig, path, ["slicer.stride_ms=10"])
    # an override of a whole section is named for the key inside it
    with pytest.raises(ConfigError, match=r"^--set slicer=\{window_ms: 0\}: slicer.window_ms"):
        load_config(InfoConfig, None, ["slicer={window_ms: 0}"])
