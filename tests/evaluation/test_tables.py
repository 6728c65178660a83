"""evaluation.tables: the paper's tables from results folders written in the tools' formats."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from applications.keypoints.config import KeypointsConfig
from applications.keypoints.metrics import TrackEvaluation, TrackMetrics
from evaluation.config_mix import config_differences, flatten
from evaluation.paper_numbers import load_paper_numbers
from evaluation.stored_results import dataset_of, dataset_of_sequence, evimo_background
from evaluation.table_format import Table, latex_escape, to_markdown
from evaluation.tables import main, write_tables
from evmoseg.config import CONFIG_DIR, REPO_ROOT, load_config, save_config
from evmoseg.errors import DataError
from evmoseg.segmentation.config import SegmentConfig
from evmoseg.train.config import TrainConfig

PAPER_TEX = REPO_ROOT.parent / "shared" / "paper" / "out-of-the-room.tex"
SYNTH = ["synth_city_test_00", "synth_dynamic_test_00", "synth_suburb_test_00"]
ROWS = {
    "raw": ["model.use_mc=false", "model.use_flow=false", "model.tam=false"],
    "mc": ["model.use_flow=false", "model.tam=false"],
    "mc_of": ["model.tam=false"],
    "mc_of_tam": [],
    "evimo": ["model.architecture=evimo", "cache_inputs=false"],
    "evimo_ecn": ["model.architecture=evimo_ecn", "cache_inputs=false"],
}
SEQUENCE_TABLES = ("keypoints", "odometry_vs_lidar", "odometry_vs_gt")
SEG_KEYS = {
    "split", "sequences", "simulated", "checkpoint", "iou", "miou", "piou", "iou_per_frame_mean",
    "temporal_consistency_pred", "temporal_consistency_gt", "flow_epe", "depth_abs_rel",
    "pose_translation_error_m", "pose_rotation_error_deg_turning", "pose_rotation_ratio_turning",
    "per_sequence", "segment_config", "mask_threshold", "train_config", "protocol",
}  # fmt: skip


# --- results folders in the tools' formats --------------------------------------------------------
def train_config(row: str = "mc_of_tam", *extra: str) -> TrainConfig:
    base = CONFIG_DIR / "train" / "lite" / "segmentation.yaml"
    return load_config(TrainConfig, base, ["optim.epochs=4", *ROWS[row], *extra])


def write_summary(
    folder: Path,
    iou: float,
    sequences=SYNTH,
    row: str = "mc_of_tam",
    extra=(),
    piou=0.5,
    simulated: bool = False,
) -> dict:
    """An evaluation.split summary.json (same keys), with the ablation's config.yaml beside it."""
    cfg = train_config(row, *extra)
    per_seq = {
        name: {
            "iou": iou, "miou": 0.5 + iou / 2, "intersection": 10, "union": 20,
            "intersection_bg": 90, "union_bg": 100, "iou_per_frame_mean": iou - 0.01,
            "frames": 99, "frames_both_empty_skipped": 0, "piou": piou + 0.01 * k,
            "piou_samples": 5, "temporal_consistency_pred": 0.6, "temporal_consistency_gt": 0.9,
            "temporal_pairs_pred": 98, "temporal_pairs_gt": 98,
            "protocol": {"iou": "summed", "piou": {"dilation": 5}, "time_tolerance_us": 5000},
            "motion": {},
        }
        for k, name in enumerate(sequences)
    }  # fmt: skip
    summary = {
        "split": "test",
        "sequences": list(sequences),
        "simulated": simulated,
        "checkpoint": f"out/train/{row}/best.pt",
        "iou": iou,
        "miou": 0.5 + iou / 2,
        "piou": piou,
        "iou_per_frame_mean": iou - 0.01,
        "temporal_consistency_pred": 0.6,
        "temporal_consistency_gt": 0.9,
        "flow_epe": 9.5,
        "depth_abs_rel": 0.7,
        "pose_translation_error_m": 0.5,
        "pose_rotation_error_deg_turning": 0.8,
        "pose_rotation_ratio_turning": 0.3,
        "per_sequence": per_seq,
        "segment_config": SegmentConfig(save_depth_flow=True).model_dump(mode="json"),
        "mask_threshold": 0.85,
        "train_config": cfg.model_dump(mode="json"),
        "protocol": "IoU/mIoU: intersections and unions summed over all windows of the split",
    }
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(summary, indent=2))
    save_config(cfg, folder / "config.yaml")
    return summary


def metrics(dynamic: int, filtered: int, hits: int, kept: float) -> TrackMetrics:
    return TrackMetrics(
        frames=100, tracks=40, kept_tracks=38, unlabelled_tracks=1, dynamic=dynamic,
        filtered=filtered, filtered_dynamic=hits, recall=hits / dynamic if dynamic else None,
        accuracy=hits / filtered if filtered else None, kept_per_frame=kept,
        dynamic_kept_per_frame=1.5, mean_track_length=12.0,
    )  # fmt: skip


def write_keypoints(out: Path, seq: str, hits: int, max_features: int = 30) -> None:
    """OUT/S/keypoints as applications.keypoints writes it (metrics, run.json, config.yaml)."""
    folder = out / seq / "keypoints"
    folder.mkdir(parents=True)
    ev = TrackEvaluation(seq, "model", metrics(10, 8, hits, 27.5), metrics(10, 0, 0, 29.0), 5000)
    (folder / "metrics.json").write_text(json.dumps(ev.to_json(), indent=2))
    run = {"sequence": seq, "masks": "model", "frames": 100, "frames_without_mask": 0,
           "frames_warped_from_camRect1": False, "tracker_frames_per_s": 900.0,
           "metrics_skipped": None}  # fmt: skip
    (folder / "run.json").write_text(json.dumps(run))
    cfg = load_config(KeypointsConfig, None, [f"tracker.max_features={max_features}"])
    save_config(cfg, folder / "config.yaml")


def traj(trans: float | None, ate: float | None = 1.0) -> dict:
    t = trans or 0.0
    per_length = [[10.0, t, 0.5, 6], [20.0, t + 1, 0.4, 6]]  # (length, trans, rot, segments)
    return {"trans_pct": trans, "rot_deg_per_100m": 0.5, "segments": 12, "ate_m": ate,
            "per_length": per_length}  # fmt: skip


def write_odometry(out: Path, seq: str, voxel: float = 1.0) -> None:
    folder = out / seq / "odometry"
    folder.mkdir(parents=True)
    m = {
        "sequence": seq, "masks": "model", "path_length_m": 62.0,
        "lengths_m": [10.0, 20.0, 30.0, 40.0, 50.0, 60.0], "short_lengths": True,
        "vs_gt": {"events": traj(7.11), "lidar": traj(2.22), "lidar_masked": traj(1.93),
                  "fused": traj(1.44, 0.333)},
        "vs_lidar": {"events": traj(6.54), "fused": traj(None)},
        "dynamic_points": {"removed_fraction": 0.8}, "flags": [], "backend_realtime_factor": 50.0,
    }  # fmt: skip
    (folder / "metrics.json").write_text(json.dumps(m))
    (folder / "config.yaml").write_text(
        f"kiss_icp:\n  voxel_size_m: {voxel}\nmasks:\n  source: model\n  results: {out}\n"
        f"data:\n  root: /somewhere/{seq}\n"
    )


def write_ground(out: Path, seq: str) -> None:
    folder = out / seq / "ground"
    folder.mkdir(parents=True)
    g = {"ground_precision": 0.912, "ground_recall": 0.95, "ground_iou": 0.871,
         "dynamic_as_ground": 120, "dynamic_as_obstacle": 3400}  # fmt: skip
    f = {**g, "ground_iou": 0.883, "dynamic_as_ground": 7, "dynamic_as_obstacle": 300}
    m = {"sequence": seq, "masks": "gt", "backend": "patchworkpp", "scans": 100,
         "unfiltered": g, "filtered": f, "dynamic_removed_fraction": 0.9,
         "static_lost_fraction": 0.02}  # fmt: skip
    (folder / "metrics.json").write_text(json.dumps(m))
    (folder / "config.yaml").write_text("backend: patchworkpp\nmasks:\n  source: gt\n")


def section(md: str, title_start: str) -> str:
    """The Markdown section whose title starts with `title_start`."""
    parts = md.split("\n## ")
    (found,) = [p for p in parts if p.startswith(title_start)]
    return found


@pytest.fixture
def full_results(tmp_path: Path) -> Path:
    """A results folder with every synthetic result: ablation rows, a main model, keypoints
    on two sequences, odometry on two, ground on one."""
    out = tmp_path / "OUT"
    for k, row in enumerate(ROWS):
        write_summary(out / "ablation" / row, 0.301 + 0.011 * k, row=row)
    write_summary(out / "segmentation" / "lite", 0.4325, extra=("optim.epochs=16",))
    write_keypoints(out, "synth_city_test_00", hits=6)
    write_keypoints(out, "synth_dynamic_test_00", hits=4)
    write_odometry(out, "synth_city_odo_00")
    write_odometry(out, "synth_dynamic_odo_00")
    write_ground(out, "synth_city_odo_00")
    return out


# --- known answers --------------------------------------------------------------------------------
def test_dataset_of_sequence_names():
    assert dataset_of_sequence("synth_city_test_00") == "synthetic"
    assert dataset_of_sequence("train/synth_*_v*") == "synthetic"  # a pattern below a split
    assert dataset_of_sequence("zurich_city_05_a") == "dsec"
    assert dataset_of_sequence("interlaken_00_b") == "dsec"
    assert dataset_of_sequence("box_seq_00") == "evimo"
    assert dataset_of_sequence("ta") == "unknown"
    assert evimo_background("box_seq_00") == "boxes"
    assert evimo_background("eval_floor_03") == "floor"
    assert evimo_background("zurich_city_05_a") is None
    assert dataset_of(["synth_a", "zurich_city_05_a"]) == "mixed"


def test_config_differences_flatten_and_ignore():
    a = {"optim": {"epochs": 4, "lr": 1e-3}, "init": ["x"], "device": "cpu"}
    b = {"optim": {"epochs": 16, "lr": 0.001}, "init": ["y"], "device": "cuda", "seed": 1}
    assert flatten(a) == {"optim.epochs": 4, "optim.lr": 1e-3, "init": ("x",), "device": "cpu"}
    diffs = config_differences(a, b, ignore=("init", "*device"))
    assert diffs == {"optim.epochs": (4, 16), "seed": ("<absent>", 1)}


def test_latex_and_markdown_escaping():
    assert latex_escape("a_b 5% --rows x -> y") == r"a\_b 5\% -{}-rows x $\rightarrow$ y"
    t = Table("k", "T", "cap", ("a", "b"), ((("x|y", "1"),),))
    assert "| x\\|y | 1 |" in to_markdown(t)
    with pytest.raises(ValueError, match="does not match header"):
        Table("k", "T", "cap", ("a", "b"), ((("only one",),),))


def test_paper_numbers_are_the_papers():
    """Every transcribed value is printed in the paper's table with the same label."""
    if not PAPER_TEX.is_file():
        pytest.skip(f"paper source not present ({PAPER_TEX})")
    tex = PAPER_TEX.read_text()
    blocks = re.findall(r"\\begin\{table\}.*?\\end\{table\}", tex, re.S)
    paper = load_paper_numbers()
    for name in type(paper).model_fields:
        table = getattr(paper, name)
        (block,) = [b for b in blocks if f"\\label{{{table.label}}}" in b]
        cells = [v for row in table.rows.values() for v in row.values()]
        cells += list((table.average or {}).values())
        assert cells, name
        for value in cells:
            assert re.search(rf"(?<![\d.]){re.escape(value)}(?![\d])", block), (name, value)
        for row in table.rows if name in SEQUENCE_TABLES else ():  # escaped underscores
            assert row.replace("_", "\\_").lower() in block.lower(), (name, row)


# --- the tables -----------------------------------------------------------------------------------
def test_numbers_appear_and_absent_data_says_not_run(full_results):
    res = write_tables(full_results, full_results / "tables.md")
    md = res.markdown.read_text()
    assert len(res.tables) == 10
    t1 = section(md, "Table 1:")
    assert "| EV-IMO | 31.61 | not run: needs DSEC + DSEC-MOTS | 34.50 (67.25) |" in t1
    assert "| EV-IMO w/ ECN | 39.95 | not run: needs DSEC + DSEC-MOTS | 35.60 (67.80) |" in t1
    assert "| Ours | 52.86 | not run: needs DSEC + DSEC-MOTS | 33.40 (66.70) |" in t1
    assert "4 epochs" in t1 and "synthetic" in t1
    assert "validation split): evimo 0.85, evimo_ecn 0.85, mc_of_tam 0.85." in t1
    # main models are named by their folder (two of them may share a row name)
    assert re.search(r"validation split\): segmentation/\w+ 0\.\d\d", section(md, "Table 1b"))
    t4 = section(md, "Table 4:")
    assert "| x |  |  | 51.48 (75.46) | not run: needs DSEC + DSEC-MOTS | 67.68 (82.57) " in t4
    assert "| not run: needs EV-IMO | 31.20 (65.60) |" in t4
    assert "| Ours (this code) | not run: needs EV-IMO |" in section(md, "Table 2:")
    assert "not run: needs EV-IMO" in section(md, "Table 3:")
    t1b = section(md, "Table 1b")
    assert "| segmentation/lite |" in t1b and "16 epochs" in t1b and "| 43.25 |" in t1b
    t5 = section(md, "Table 5:")
    assert "| zurich_city_05_a | DSEC-MOTS | - | 66 | 43 | not run: needs DSEC + DSEC-MOTS |" in t5
    assert (
        "| synth_city_test_00 | synthetic (evmoseg.sim) | model | - | - | 75.0 | 60.0 | 10 " in t5
    )
    assert "| synth_city_test_00 | synthetic (evmoseg.sim) | none | - | - | - | - | 10 | - |" in t5
    assert "| pooled (2 sequences) | synthetic (evmoseg.sim) | model | - | - | 62.5 | 50.0 |" in t5
    t6 = section(md, "Table 6:")
    assert "| thun_01_b | DSEC | 2.59 | 0.34 | not run: needs DSEC (events + LiDAR) |" in t6
    assert "| synth_city_odo_00 | synthetic (evmoseg.sim) | - | - | 6.54 | 0.50 | n/a |" in t6
    assert "10-60 m (short), path 62 m" in t6 and "| average (ours, 2 sequences) |" in t6
    t7 = section(md, "Table 7:")
    assert (
        "| 2023-05-10-16-23-24 | own recordings | 1.083 | 0.599 | not run: needs the authors'" in t7
    )
    assert "| 7.11 | 2.22 | 1.93 | 1.44 | 1.000 | 1.000 | 1.000 | 0.333 |" in t7
    t8 = section(md, "Table 8")
    assert "| synth_city_odo_00 | synthetic (evmoseg.sim) | gt | 91.2 -> 91.2 |" in t8
    assert "| 87.1 -> 88.3 | 120 -> 7 | 3400 -> 300 | 90.0 | 2.0 |" in t8
    # odometry ran on synth_dynamic_odo_00 but ground did not: a row says so
    assert "| synth_dynamic_odo_00 | synthetic (evmoseg.sim) | - | not run: needs python -m " in t8
    names = {p.name for p in res.plots}
    assert {"table4_ablation.png", "table5_keypoints.png", "table7_error_vs_length.png"} <= names
    for plot in res.plots:
        assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({plot.name})" in md
    tex = res.latex.read_text()
    assert tex.count(r"\begin{tabular}") == 10 and tex.rstrip().endswith(r"\end{document}")
    assert r"synth\_city\_test\_00" in tex and "synth_city" not in tex
    assert r"\includegraphics[width=0.8\textwidth]{table4_ablation.png}" in tex
    unescaped = re.sub(r"\\[{}%_&#$]", "", tex)
    assert unescaped.count("{") == unescaped.count("}")
    assert tex.count("\\begin{") == tex.count("\\end{")


def test_empty_results_folder_gives_every_table_not_run(tmp_path):
    res = write_tables(tmp_path, tmp_path / "t.md", tmp_path / "t.tex")
    md = res.markdown.read_text()
    assert res.plots == () and (tmp_path / "t.tex").is_file()
    assert "not run: needs python -m evaluation.split" in md
    assert "not run: needs python -m applications.keypoints --seq S --out OUT" in md
    assert "not run: needs python -m applications.odometry --seq S --out OUT" in md
    assert "not run: needs python -m evaluation.ablation --rows raw" in md
    with pytest.raises(DataError, match="does not exist"):
        write_tables(tmp_path / "missing", tmp_path / "t.md")


def test_real_data_summaries_fill_the_dsec_and_evimo_rows(tmp_path):
    out = tmp_path / "OUT"
    write_summary(out / "segmentation" / "dsec", 0.5286, sequences=["zurich_city_05_a"])
    evimo = ["box_seq_00", "box_seq_01", "floor_seq_00", "wall_seq_00", "table_seq_00"]
    write_summary(out / "segmentation" / "evimo", 0.681, sequences=evimo, piou=0.8)
    # a fast sequence scored, but the SpikeMS protocol kept none of its samples
    path = out / "segmentation" / "evimo" / "summary.json"
    summary = json.loads(path.read_text())
    summary["sequences"].append("fast_seq_00")
    summary["per_sequence"]["fast_seq_00"] = {
        **summary["per_sequence"]["wall_seq_00"],
        "piou": float("nan"),
        "piou_samples": 0,
    }
    path.write_text(json.dumps(summary))
    write_summary(out / "ablation" / "dsec_evimo", 0.40, ["zurich_city_05_a"], row="evimo")
    md = write_tables(out, out / "tables.md").markdown.read_text()
    t1 = section(md, "Table 1:")
    assert "| EV-IMO | 31.61 | 40.00 |" in t1  # from the ablation folder, by its config
    # the ablation folder holds DSEC rows, so "Ours" must come from it too (one schedule)
    assert "| Ours | 52.86 | not run: needs DSEC + DSEC-MOTS |" in t1
    assert "| Ours (this code) | 80.00 | 68.10 | 84.05 |" in section(md, "Table 2:")
    # boxes: box_seq_00 0.80 and box_seq_01 0.81 (5 samples each), fast: no sample kept
    t3 = section(md, "Table 3:")
    assert "| Ours (this code) | 80.5 | 82.0 | 83.0 | 84.0 | no sample kept |" in t3
    t4 = section(md, "Table 4:")
    assert "| x | x | x | 52.86 (76.16) | 52.86 (76.43) | 68.09 (83.22) | 68.10 (84.05) |" in t4


def test_mixed_configs_are_refused_unless_allowed(full_results, capsys):
    write_summary(full_results / "ablation" / "mc", 0.3, row="mc", extra=("optim.epochs=9",))
    with pytest.raises(
        DataError, match=r"mc_of: table 4 .*ablation/mc in train_config\.optim\.epochs: 9 vs 4"
    ):
        write_tables(full_results, full_results / "tables.md")
    args = ["--results", str(full_results), "--out", str(full_results / "tables.md")]
    assert main(args) == 2
    assert "optim.epochs: 9 vs 4" in capsys.readouterr().err
    res = write_tables(full_results, full_results / "tables.md", allow_mixed=True)
    assert "MIXED CONFIGS (allowed)" in section(res.markdown.read_text(), "Table 4:")


def test_keypoint_runs_with_different_trackers_are_refused(full_results):
    shutil.rmtree(full_results / "synth_dynamic_test_00" / "keypoints")
    write_keypoints(full_results, "synth_dynamic_test_00", hits=4, max_features=50)
    with pytest.raises(DataError, match=r"table 5.*tracker\.max_features: 30 vs 50"):
        write_tables(full_results, full_results / "tables.md")


def test_odometry_runs_with_different_kiss_icp_are_refused(full_results):
    shutil.rmtree(full_results / "synth_dynamic_odo_00" / "odometry")
    write_odometry(full_results, "synth_dynamic_odo_00", voxel=0.5)
    with pytest.raises(DataError, match=r"kiss_icp\.voxel_size_m: 1\.0 vs 0\.5"):
        write_tables(full_results, full_results / "tables.md")


def test_ablation_rows_are_identified_by_config_not_folder(tmp_path):
    out = tmp_path / "OUT"
    write_summary(out / "ablation" / "raw", 0.3, row="mc_of_tam")
    with pytest.raises(DataError, match="folder says row 'raw', its config is 'mc_of_tam'"):
        write_tables(out, out / "tables.md")
    shutil.rmtree(out / "ablation" / "raw")
    write_summary(out / "ablation" / "full_a", 0.3, row="mc_of_tam")
    write_summary(out / "ablation" / "full_b", 0.3, row="mc_of_tam")
    with pytest.raises(DataError, match="also in"):
        write_tables(out, out / "tables.md")


@pytest.fixture(scope="module")
def real_split_results(tiny_data, tiny_checkpoint, tmp_path_factory) -> Path:
    """A results folder written by evaluation.split itself (tiny data, val split)."""
    from evaluation.split import score_split

    out = tmp_path_factory.mktemp("split")
    score_split(tiny_data, "val", tiny_checkpoint, out, progress=False)
    return out


def test_summary_writer_matches_evaluation_split_keys(real_split_results):
    """The summaries above carry exactly the keys of a real evaluation.split summary."""
    real = json.loads((real_split_results / "summary.json").read_text())
    assert set(real) == SEG_KEYS


def test_real_split_results_folder(real_split_results, tmp_path):
    out = tmp_path / "OUT"
    shutil.copytree(real_split_results, out / "segmentation" / "lite")
    summary = json.loads((real_split_results / "summary.json").read_text())
    args = ["--results", str(out), "--out", str(out / "tables.md")]
    assert main(args) == 0
    t1b = section((out / "tables.md").read_text(), "Table 1b")
    epochs = summary["train_config"]["optim"]["epochs"]
    assert f"| {100 * summary['iou']:.2f} | {100 * summary['miou']:.2f} |" in t1b
    assert f"{epochs} epochs" in t1b and (out / "tables.tex").is_file()
    # evaluation.split's own folder as OUT: its summary is the main model
    lite = out / "segmentation" / "lite"
    md = write_tables(lite, tmp_path / "lite.md").markdown.read_text()
    assert f" {summary['split']} | segmentation stage:" in md and "| lite (OUT) |" in md
    assert f"| {100 * summary['iou']:.2f} | {100 * summary['miou']:.2f} |" in md


def test_mask_label_names_an_applications_own_operating_point():
    from evaluation.application_tables import _masks
    from evaluation.stored_results import AppRun

    def label(metrics_masks: str, masks_cfg: dict) -> str:
        run = AppRun("ground", "s", Path("s"), {"masks": metrics_masks}, {"masks": masks_cfg},
                     None, None)  # fmt: skip
        return _masks(run)

    assert label("model", {"threshold": None, "hold_us": 0}) == "model"
    assert label("model", {"threshold": 0.3, "hold_us": 200_000}) == "model (p >= 0.3, held 200 ms)"
    assert label("results", {"threshold": None, "hold_us": 100_000}) == "results (held 100 ms)"
    assert label("gt", {"threshold": 0.3, "hold_us": 200_000}) == "gt"  # GT has no probabilities


def test_table5_shows_the_per_frame_and_per_track_rows_of_a_per_track_run():
    from evaluation.application_tables import (
        PER_FRAME,
        PER_TRACK,
        _keypoint_rows,
        _pooled_keypoint_rows,
    )
    from evaluation.stored_results import AppRun

    def run(seq: str, per_frame: TrackMetrics | None) -> AppRun:
        ev = TrackEvaluation(
            seq, "model", metrics(10, 8, 6, 27.5), metrics(10, 0, 0, 29.0), 5000,
            per_frame=per_frame,
        )  # fmt: skip
        m = ev.to_json()
        assert ("per_frame" in m) is (per_frame is not None)
        return AppRun("keypoints", seq, Path(seq), m, {"masks": {}}, {"masks": "model"}, None)

    framed = metrics(10, 20, 5, 29.5)
    rows = _keypoint_rows(run("synth_city_test_00", framed), "-", "-")
    assert [r[2] for r in rows] == ["none", f"model, {PER_FRAME}", f"model, {PER_TRACK}"]
    assert rows[1][5:7] == ("25.0", "50.0") and rows[2][5:7] == ("75.0", "60.0")
    assert [r[2] for r in _keypoint_rows(run("synth_city_test_00", None), "-", "-")] == [
        "none",
        "model",
    ]
    pooled = _pooled_keypoint_rows(
        [run("synth_city_test_00", framed), run("synth_suburb_test_00", framed)], "synthetic"
    )
    assert [r[2] for r in pooled] == ["none", f"model, {PER_FRAME}", f"model, {PER_TRACK}"]
    assert pooled[1][5:9] == ("25.0", "50.0", "20", "40")  # 10 of 40 filtered, of 20 dynamic


def test_out_of_the_room_table(tmp_path):
    out = tmp_path / "OUT"
    evimo = ["box/eval/box_test_00", "wall/eval/wall_test_00"]
    indoor = ("data.train=[box/train/*,wall/train/*]",)
    both = ("data.train=[synth_city_00,box/train/*]",)
    write_summary(out / "segmentation" / "lite", 0.60, simulated=True)
    write_summary(out / "domains" / "lite_indoors", 0.20, evimo, simulated=True)
    write_summary(out / "segmentation" / "evimo", 0.70, evimo, extra=indoor, simulated=True)
    write_summary(out / "domains" / "evimo_outdoors", 0.10, extra=indoor, simulated=True)
    write_summary(out / "domains" / "joint_out", 0.58, extra=both, simulated=True)
    write_summary(out / "domains" / "joint_in", 0.66, evimo, extra=both, simulated=True)
    md = write_tables(out, out / "tables.md").markdown.read_text()
    t = section(md, "Out of the room")
    assert "| outdoor (synthetic streets) | 60.00 | 20.00 | 40.0 |" in t
    assert "| indoor (EV-IMO format) | 10.00 | 70.00 | 60.0 |" in t
    assert "| both | 58.00 | 66.00 | outdoor +2.0, indoor +4.0 |" in t
    # our indoor row in table 2 says its data was simulated
    assert "| Ours (this code; synthetic EV-IMO-format data) | 50.00 | 70.00 |" in section(
        md, "Table 2:"
    )
    write_summary(out / "domains" / "again", 0.3, evimo, simulated=True)
    with pytest.raises(DataError, match="trained on synthetic scored on EV-IMO is also in"):
        write_tables(out, out / "tables.md")
