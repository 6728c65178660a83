"""`python -m evaluation.model_card --checkpoint C --summary OUT/summary.json --out MODEL_CARD.md`.

Writes the model card of a shipped checkpoint from its own training config and the scores of a
results folder (`evaluation.split`), so no number in it is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from evmoseg.cli import add_debug_arg, main_entry
from evmoseg.io import atomic_open


def _f(v: float, digits: int = 3) -> str:
    return "n/a" if v is None or v != v else f"{v:.{digits}f}"


# What differs between the ego-motion variants: (world, split command, limits, the training
# folder of its make target, taken for checkpoints trained elsewhere)
_VARIANTS = {
    "depth_pose": (
        "the synthetic streets",
        "`python -m evaluation.split --split test`",
        "box-shaped procedural streets, a fixed sun, ESIM-style sensors. It is a working "
        "default for the demo and the applications, not a substitute for training on DSEC / "
        "DSEC-MOTS (`configs/train/paper/`)",
        "out/train/lite/segmentation",
    ),
    "homography": (
        "the indoor synthetic world (EV-IMO npz layout)",
        "`python -m evaluation.split --data-root data/evimo --split eval --window-ms 25`",
        "procedural rooms of boxes, tables and posters, box-shaped objects, a fixed light, a "
        "DAVIS346-like ESIM-style sensor. It is the EV-IMO variant (homography ego-motion, 25 ms "
        "windows), not a substitute for training on the EV-IMO release (`configs/train/evimo/`)",
        "out/train/evimo_lite/segmentation",
    ),
}

_STAGES = "then the stages motion_compensation, optical_flow and segmentation"
# The make target that wrote a training folder: (data configs, target, what it runs)
_COMMANDS = {
    "out/train/lite/segmentation": (
        ["configs/sim/dataset.yaml"],
        "train-lite",
        f"data generation, {_STAGES} from `configs/train/lite/`",
    ),
    "out/train/evimo_lite/segmentation": (
        ["configs/sim/evimo.yaml"],
        "train-evimo-lite",
        f"data generation, {_STAGES} from `configs/train/evimo_lite/`",
    ),
    "out/train/lite/segmentation_varied": (
        ["configs/sim/dataset.yaml", "configs/sim/dataset_varied.yaml"],
        "train-varied",
        "make train-lite first where its model is missing, data generation, then the "
        "segmentation stage of `configs/train/lite/segmentation_varied.yaml`, which fine-tunes "
        "that model's segmentation network on its frozen depth, pose and flow networks",
    ),
}


def model_card(checkpoint: Path, summary: dict, training_notes: str = "") -> str:
    """Markdown model card: architecture, data, command, training, test metrics, limits."""
    from evmoseg.checkpoint import (
        checkpoint_mask_threshold,
        checkpoint_model_config,
        load_checkpoint,
    )
    from evmoseg.models import build_networks, count_parameters

    ckpt = load_checkpoint(checkpoint)
    model = checkpoint_model_config(ckpt, checkpoint)
    cfg = ckpt.get("config") or {}
    data = cfg.get("data", {})
    n_params = count_parameters(build_networks(model))
    res = ckpt.get("resolution")
    world, split_command, limits, default_out = _VARIANTS[model.ego_motion]
    out_dir = cfg.get("out_dir")
    if out_dir not in _COMMANDS:
        out_dir = default_out
    data_configs, target, runs = _COMMANDS[out_dir]
    data_text = " and ".join(f"`{c}`" for c in data_configs)
    nets = "depth, pose" if model.ego_motion == "depth_pose" else "homography"
    rows = [
        ("moving-object IoU (summed over all test windows)", _f(summary["iou"])),
        ("mIoU", _f(summary["miou"])),
        ("moving-object IoU, per-window mean", _f(summary["iou_per_frame_mean"])),
        ("pIoU (event pixels, SpikeMS protocol)", _f(summary["piou"])),
        (
            "temporal consistency of predicted masks (GT masks)",
            f"{_f(summary['temporal_consistency_pred'])} "
            f"({_f(summary['temporal_consistency_gt'])})",
        ),
        ("flow EPE at t1 (px, sensor resolution)", _f(summary["flow_epe"], 2)),
    ]
    if model.ego_motion == "depth_pose":  # the homography variant predicts neither
        rows += [
            ("depth abs-rel (metric)", _f(summary["depth_abs_rel"])),
            (
                "pose translation error per 100 ms window (m; the pose net, contrast-refined)",
                _f(summary["pose_translation_error_m"]),
            ),
            (
                "pose rotation error in turns, deg (turn angle estimated / GT; drives that turn)",
                f"{_f(summary.get('pose_rotation_error_deg_turning'), 2)} "
                f"({_f(summary.get('pose_rotation_ratio_turning'), 2)})",
            ),
        ]
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    windows = "window" if model.tam_memory == 1 else "windows"
    tam = f"on (memory: {model.tam_memory} previous {windows})" if model.tam else "off"
    counts = ""
    if model.counts is not None:
        scale, exponent = model.counts
        counts = (
            f" The counts of a window are rescaled to those of the training sensors ({scale:g}"
            f" network pixels per sensor pixel; `count_factor`, exponent {exponent:g}), so that"
            " another sensor resolution feeds the networks counts of the training range."
        )
    threshold = checkpoint_mask_threshold(ckpt)
    val = ckpt.get("metrics") or {}
    if "val_threshold" in val:
        calibration = (
            f"the threshold that scored best on the validation split (IoU "
            f"{_f(val['val_iou'])}, {_f(val['val_iou_at_half'])} at 0.5)"
        )
    else:
        calibration = "the default"
    return f"""# Model card: {checkpoint.name}

**What it is.** evmoseg networks ({model.encoder} encoders using {model.encoder_stages} of their 5
stages, U-Net decoders {list(model.decoder_channels)}, temporal attention {tam} at the
stride-{2**model.encoder_stages} bottleneck; {nets}, flow and segmentation networks,
{n_params / 1e6:.2f} M parameters), trained on {world} only, at {res[0]}x{res[1]}
network input. The pipeline resizes
event windows of any sensor resolution to that input and the masks back.{counts} A pixel is
moving where its probability reaches {threshold:.2f}: {calibration}; `--set mask_threshold=...`
changes it.

**Data.** {data_text} (generated with `python -m evmoseg.sim.dataset`): train
{data.get("train")}, validation {data.get("val")}; the test split
({", ".join(summary["sequences"])}) uses seeds never seen in training.

**Command.** `make {target}` ({runs}), then
`python -m evmoseg.export --checkpoint {out_dir}/best.pt --out {checkpoint}`.
Training: {training_notes or "see the training logs"}.

**Test split** ({split_command}, {len(summary["sequences"])} sequences):

| metric | value |
| --- | --- |
{table}

**Limits.** Trained on synthetic data only: {limits}. Short CPU schedule (a few epochs per stage).
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `python -m evaluation.model_card`."""
    parser = argparse.ArgumentParser(prog="python -m evaluation.model_card", description=__doc__)
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--summary", required=True, help="OUT/summary.json of evaluation.split")
    parser.add_argument("--out", required=True, help="Markdown file to write")
    parser.add_argument("--training-notes", default="")
    add_debug_arg(parser)
    return parser


def run(args: argparse.Namespace) -> int:
    """Write the model card, say where."""
    summary = json.loads(Path(args.summary).read_text())
    text = model_card(Path(args.checkpoint), summary, args.training_notes)
    with atomic_open(args.out) as f:
        f.write(text)
    print(f"wrote {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `evmoseg-model-card` and `python -m evaluation.model_card`."""
    return main_entry(build_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
