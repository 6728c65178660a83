"""The training loop: one function for every stage; reads top to bottom.

Single process on CPU or GPU, or many processes launched by torchrun (DistributedDataParallel;
nccl on GPUs, gloo on CPUs). Resuming (`resume=True`) continues exactly: networks, optimizer,
RNG states, epoch and the position inside the epoch come from `last.pt`, the data order and the
augmentations are functions of (seed, epoch, index).
"""

from __future__ import annotations

import csv
import logging
import math
import os
import random
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader, Sampler
from tqdm import tqdm

from evmoseg.checkpoint import (
    DEFAULT_MASK_THRESHOLD,
    load_checkpoint,
    load_state,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from evmoseg.config import resolve_data_root, save_config
from evmoseg.data.sequence import (
    candidate_paths,
    check_sequence_name,
    detect_format,
    is_sequence_pattern,
)
from evmoseg.data.windows_dataset import WindowDataset
from evmoseg.errors import ConfigError, DataError, EvmosegError
from evmoseg.io import atomic_open
from evmoseg.metrics import IoUAccumulator
from evmoseg.models import build_networks, count_parameters
from evmoseg.train.config import TRAINED_NETS, OptimConfig, TrainConfig
from evmoseg.train.input_cache import CachedInputDataset, cached_input_dataset
from evmoseg.train.stages import (
    motion_compensation_step,
    optical_flow_step,
    segmentation_step,
    stage_ground_truth,
)

log = logging.getLogger(__name__)


@dataclass
class TrainResult:
    """What a run ended with: steps done, last validation metrics, checkpoint paths."""

    steps: int
    epochs: int
    val: dict[str, float] = field(default_factory=dict)
    last: Path | None = None
    best: Path | None = None


class EpochSampler(Sampler[int]):
    """A permutation of the dataset per (seed, epoch), sharded over ranks, from a start offset
    (so a resumed epoch skips the samples already seen without loading them)."""

    def __init__(self, n: int, seed: int, rank: int = 0, world: int = 1):
        self.n, self.seed, self.rank, self.world = n, seed, rank, world
        self.epoch, self.start = 0, 0

    def set_epoch(self, epoch: int, start: int = 0) -> None:
        self.epoch, self.start = epoch, start

    def indices(self) -> list[int]:
        g = torch.Generator().manual_seed(self.seed * 1_000_003 + self.epoch)
        perm = torch.randperm(self.n, generator=g).tolist()
        per_rank = math.ceil(self.n / self.world)
        perm = (perm * 2)[: per_rank * self.world]  # pad so every rank gets as many samples
        return perm[self.rank :: self.world]

    def __iter__(self) -> Iterator[int]:
        return iter(self.indices()[self.start :])

    def __len__(self) -> int:
        return len(self.indices()) - self.start


def _distributed() -> tuple[int, int, int]:
    """(rank, world size, local rank); initialises the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend)
    if world > 1:
        return dist.get_rank(), world, int(os.environ.get("LOCAL_RANK", "0"))
    return 0, 1, 0


def _device(cfg: TrainConfig, local_rank: int) -> torch.device:
    if cfg.device != "auto":
        return torch.device(cfg.device)
    return torch.device(f"cuda:{local_rank}" if torch.cuda.is_available() else "cpu")


def resolve_sequences(root: Path, names: list[str]) -> list[Path]:
    """Sequence folders (or EV-IMO npz files) by name under root (any split), failing with the
    missing names. A name with glob characters (`box/train/*`) stands for every sequence of a
    known format that it matches, in sorted order."""
    paths, missing = [], []
    for name in names:
        if is_sequence_pattern(name):
            pattern = check_sequence_name(name)  # no pattern reaches outside the root
            found = [p for p in sorted(root.glob(pattern)) if detect_format(p) is not None]
            (paths.extend(found) if found else missing.append(name))
            continue
        found = [p for p in candidate_paths(root, name) if p.exists()]
        (paths.append(found[0]) if found else missing.append(name))
    if missing:
        raise DataError(root, f"sequences not found: {', '.join(missing)}")
    return paths


def _set_seed(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _batch_to(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def stage_loss(cfg: TrainConfig, nets, batch) -> tuple:
    """(total, terms, mask probabilities or None) of the configured stage on one batch."""
    if cfg.stage == "motion_compensation":
        return (*motion_compensation_step(nets, batch, cfg.loss), None)
    if cfg.stage == "optical_flow":
        return (*optical_flow_step(nets, batch, cfg.loss), None)
    return segmentation_step(nets, cfg.model, batch, cfg.loss)


def build_nets(cfg: TrainConfig) -> tuple[dict[str, nn.Module], list[str], set[str]]:
    """The networks of cfg.model initialised from cfg.init checkpoints (those in cfg.init_nets, when
    set): (nets, names this stage trains, names whose weights are trained: these and the ones
    loaded trained).

    Networks this stage does not train are frozen. A network is taken from a checkpoint only
    where it was trained (`trained_checkpoint_nets`): every checkpoint also stores the untrained
    copies of the other networks, which must never overwrite a trained one. The segmentation
    stage refuses frozen networks that no init checkpoint trained (their random weights would
    feed the segmentation)."""
    nets = build_networks(cfg.model)
    trained = [n for n in TRAINED_NETS[cfg.stage] if n in nets]
    if not trained:
        raise ConfigError(f"stage {cfg.stage} trains none of the networks {sorted(nets)}")
    known = {name for names in TRAINED_NETS.values() for name in names}
    if unknown := sorted(set(cfg.init_nets or ()) - known):
        raise ConfigError(f"init_nets: no network named {', '.join(unknown)} ({sorted(known)})")
    wanted = set(nets) if cfg.init_nets is None else set(cfg.init_nets) & set(nets)
    loaded: set[str] = set()
    for path in cfg.init:
        ckpt = load_checkpoint(path)
        _check_output_scales(cfg, ckpt, path)
        for name in trained_checkpoint_nets(ckpt) & wanted:
            load_state(nets[name], ckpt["nets"][name], name, path)
            loaded.add(name)
    untrained = sorted(set(nets) - set(trained) - loaded)
    if cfg.stage == "segmentation" and untrained:
        raise ConfigError(
            f"no init checkpoint has trained {', '.join(untrained)} (init: {list(cfg.init)}): "
            "train the motion_compensation and optical_flow stages first and list their best.pt"
        )
    for name, net in nets.items():
        net.requires_grad_(name in trained)
        net.train(name in trained)
    return nets, trained, set(trained) | loaded


def trained_checkpoint_nets(ckpt: dict) -> set[str]:
    """Names of the networks a checkpoint holds trained weights of: its `trained_nets`, else (older
    checkpoints) those its own stage trained."""
    names = ckpt.get("trained_nets")
    return set(names) if names is not None else set(TRAINED_NETS.get(ckpt.get("stage", ""), ()))


# Model settings that scale network inputs or outputs without showing in the weights: a frozen
# network loaded under other values would silently predict other depths, motions or flows.
OUTPUT_SCALES = (
    "num_bins",
    "min_depth_m",
    "max_depth_m",
    "pose_scale",
    "pose_translation_scale",
    "flow_scale",
    "homography_scale",
    "counts_at_scale",
    "counts_exponent",
)


def _check_output_scales(cfg: TrainConfig, ckpt: dict, path) -> None:
    """Raise ConfigError when an init checkpoint was trained with other output scales."""
    theirs = ckpt.get("model_config") or {}
    ours = cfg.model.model_dump()
    differ = [
        f"{k}: {theirs[k]} there, {ours[k]} here"
        for k in OUTPUT_SCALES
        if k in theirs and theirs[k] != ours[k]
    ]
    if differ:
        raise ConfigError(f"init checkpoint {path} has other output scales: {'; '.join(differ)}")


@torch.no_grad()
def validate(cfg: TrainConfig, nets, loader, device) -> dict[str, float]:
    """Mean validation loss, and IoU (summed over windows) for the segmentation stage.

    Runs on a forked RNG: validating must not change the training's random stream (exact
    resume, and the same run whether or not it validated in between)."""
    with torch.random.fork_rng(devices=[]):
        return _validate(cfg, nets, loader, device)


# Candidate mask thresholds scored on the validation windows: the 10x weighted BCE moves the
# best decision threshold above 0.5 (for an unbiased posterior, 0.5 becomes 10/11), finer steps
# near 1 where the synthetic models' best lies.
MASK_THRESHOLDS = (*(round(0.05 * k, 2) for k in range(1, 20)), 0.97, 0.98, 0.99)


def _validate(cfg: TrainConfig, nets, loader, device) -> dict[str, float]:
    modes = {k: n.training for k, n in nets.items()}
    for n in nets.values():
        n.eval()
    total, count = 0.0, 0
    accs = {th: IoUAccumulator() for th in MASK_THRESHOLDS}
    for batch in loader:
        batch = _batch_to(batch, device)
        loss, _, prob = stage_loss(cfg, nets, batch)
        total += float(loss) * len(batch["t1_us"])
        count += len(batch["t1_us"])
        if prob is not None:
            for i in range(len(prob)):
                if bool(batch["has_mask_fwd"][i]):
                    p = prob[i, 0].cpu().numpy()
                    gt = (batch["mask_fwd"][i, 0] > 0.5).cpu().numpy()
                    valid = batch["mask_fwd_valid"][i, 0].cpu().numpy()
                    for th, acc in accs.items():
                        acc.add(p >= th, gt, valid)
    for k, n in nets.items():
        n.train(modes[k])
    out = {"val_loss": total / max(count, 1)}
    if accs[0.5].union:
        # a threshold that leaves no moving pixel where the GT has none scores no IoU (NaN)
        best = max(MASK_THRESHOLDS, key=lambda th: accs[th].iou if accs[th].union else -1.0)
        out.update(val_iou=accs[best].iou, val_threshold=best, val_iou_at_half=accs[0.5].iou)
    return out


def _score(cfg: TrainConfig, metrics: dict[str, float]) -> float:
    """Higher is better: IoU (at the best threshold) for segmentation, the negative loss
    otherwise."""
    return metrics.get("val_iou", -metrics["val_loss"])


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True) -> TrainResult:
    """Train cfg.stage; writes config.yaml, metrics.csv (training terms), val.csv, last.pt and
    best.pt in cfg.out_dir."""
    rank, world, local_rank = _distributed()
    device = _device(cfg, local_rank)
    out = Path(cfg.out_dir)
    _set_seed(cfg.seed)

    # 1. Networks: built from the model config, initialised and frozen as the stage says
    nets, trained, learned = build_nets(cfg)
    layout = torch.channels_last if cfg.channels_last else torch.contiguous_format
    for net in nets.values():
        net.to(device, memory_format=layout)
    modules = {n: nets[n] for n in trained}
    if world > 1:
        ids = [device.index] if device.type == "cuda" else None
        modules = {
            n: nn.parallel.DistributedDataParallel(m, device_ids=ids) for n, m in modules.items()
        }
    step_nets = {**nets, **modules}
    params = [p for n in trained for p in nets[n].parameters()]
    optimizer = torch.optim.Adam(params, lr=cfg.optim.lr)

    # 2. Data: windows of the named sequences; the sampler fixes the order per epoch
    root = resolve_data_root(cfg.data.root)
    if not cfg.data.train:
        raise ConfigError("data.train lists no sequences")
    windows = cfg.data.windows
    if cfg.stage == "segmentation" and cfg.model.tam and windows.history == 0:
        windows = windows.model_copy(update={"history": cfg.model.tam_memory})
    train_seqs = resolve_sequences(root, cfg.data.train)
    needs = stage_ground_truth(cfg.stage, cfg.model)
    counts = cfg.model.counts
    train_ds = WindowDataset(train_seqs, windows, cfg.seed, cfg.data.masks, needs, counts=counts)
    if cfg.cache_inputs:
        train_ds = _cached(cfg, nets, train_ds, device)
    sampler = EpochSampler(len(train_ds), cfg.seed, rank, world)
    loader_kw = {"batch_size": cfg.optim.batch_size, "num_workers": cfg.data.num_workers}
    # the loader's own generator: creating an iterator must not draw from the global RNG (which
    # the losses use), or a resumed epoch would continue a different random stream
    loader_rng = torch.Generator().manual_seed(cfg.seed)
    train_loader = DataLoader(
        train_ds, sampler=sampler, drop_last=True, generator=loader_rng, **loader_kw
    )
    val_loader = None
    if cfg.data.val:
        val_windows = windows.model_copy(
            update={"augment": windows.augment.model_copy(update={"enabled": False})}
        )
        val_seqs = resolve_sequences(root, cfg.data.val)
        val_ds = WindowDataset(
            val_seqs, val_windows, cfg.seed, cfg.data.masks, needs, counts=counts
        )
        if cfg.cache_inputs:
            val_ds = _cached(cfg, nets, val_ds, device)
        val_loader = DataLoader(
            val_ds, shuffle=False, generator=torch.Generator().manual_seed(cfg.seed), **loader_kw
        )
    steps_per_epoch = len(sampler) // cfg.optim.batch_size
    if steps_per_epoch == 0:
        raise ConfigError(f"{len(train_ds)} windows give no full batch of {cfg.optim.batch_size}")

    # 3. State: fresh, or exactly where the last checkpoint left off
    epoch, step, best = 0, 0, -math.inf
    last_path, best_path = out / "last.pt", out / "best.pt"
    if resume and last_path.is_file():
        ckpt = load_checkpoint(last_path)
        for name in trained:
            load_state(nets[name], ckpt["nets"][name], name, last_path)
        optimizer.load_state_dict(ckpt["optimizer"])
        set_rng_state(ckpt["rng"])
        epoch, step, best = ckpt["epoch"], ckpt["step"], ckpt.get("best", -math.inf)
        log.info("resumed %s at epoch %d, step %d", last_path, epoch, step)
    if rank == 0:
        save_config(cfg, out / "config.yaml")
        for name in ("metrics.csv", "val.csv"):  # rows a killed run logged after its checkpoint
            truncate_csv_log(out / name, step)
        log.info(
            "stage %s: training %s (%d parameters) on %d windows, %d steps per epoch",
            cfg.stage,
            ", ".join(trained),
            count_parameters(modules),
            len(train_ds),
            steps_per_epoch,
        )

    def checkpoint(path: Path, metrics: dict[str, float]) -> None:
        if rank != 0:
            return
        save_checkpoint(
            path,
            model_config=cfg.model.model_dump(mode="json"),
            nets={n: net.state_dict() for n, net in nets.items()},
            trained_nets=sorted(learned),
            stage=cfg.stage,
            epoch=epoch,
            step=step,
            best=best,
            optimizer=optimizer.state_dict(),
            config=cfg.model_dump(mode="json"),
            rng=rng_state(),
            resolution=list(windows.resolution),
            metrics=metrics,
            mask_threshold=metrics.get("val_threshold", DEFAULT_MASK_THRESHOLD),
        )

    # 4. Epochs
    metrics: dict[str, float] = {}
    log_path = out / "metrics.csv"
    max_steps = cfg.optim.max_steps or steps_per_epoch * cfg.optim.epochs
    bar = tqdm(total=max_steps, initial=step, disable=not progress or rank != 0, desc=cfg.stage)
    budget = cfg.optim.max_minutes
    deadline = time.monotonic() + 60 * budget if budget else None
    out_of_time = False
    while epoch < cfg.optim.epochs and step < max_steps and not out_of_time:
        train_ds.set_epoch(epoch)
        train_ds.augment = windows.augment.enabled and (
            epoch < cfg.optim.epochs - cfg.optim.augment_off_last_epochs
        )
        start_batch = step - epoch * steps_per_epoch
        sampler.set_epoch(epoch, start_batch * cfg.optim.batch_size)
        for batch in train_loader:
            batch = _batch_to(batch, device)
            with torch.autocast(device.type, torch.bfloat16, enabled=cfg.precision == "bf16"):
                loss, terms, _ = stage_loss(cfg, step_nets, batch)
            if not torch.isfinite(loss):
                values = {k: float(v) for k, v in terms.items()}
                raise EvmosegError(
                    f"non-finite loss at step {step} (windows ending at "
                    f"{batch['t1_us'].tolist()} us): {values}"
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.optim.grad_clip:
                torch.nn.utils.clip_grad_norm_(params, cfg.optim.grad_clip)
            for group in optimizer.param_groups:
                group["lr"] = learning_rate(cfg.optim, step, steps_per_epoch * cfg.optim.epochs)
            optimizer.step()
            step += 1
            bar.update(1)
            if rank == 0 and step % cfg.log_every_steps == 0:
                _append_csv(
                    log_path,
                    {"step": step, "epoch": epoch, **{k: float(v) for k, v in terms.items()}},
                )
                bar.set_postfix(loss=f"{float(loss.detach()):.4f}")
            if step % cfg.checkpoint_every_steps == 0:
                checkpoint(last_path, metrics)
            out_of_time = _past(deadline, world, device)
            if out_of_time or step >= max_steps or step % steps_per_epoch == 0:
                break
        if step % steps_per_epoch == 0:
            epoch += 1
        last_step = out_of_time or step >= max_steps
        if val_loader is not None and (step % steps_per_epoch == 0 or last_step):
            metrics = validate(cfg, nets, val_loader, device)
            if rank == 0:
                _append_csv(out / "val.csv", {"step": step, "epoch": epoch, **metrics})
            if _score(cfg, metrics) > best:
                best = _score(cfg, metrics)
                checkpoint(best_path, metrics)
        checkpoint(last_path, metrics)
    bar.close()
    if out_of_time:
        log.info("stage %s: training time of %g min spent at step %d", cfg.stage, budget, step)
    if val_loader is None and rank == 0:  # nothing to select on: the last weights are the best
        checkpoint(best_path, metrics)
    if world > 1:
        dist.barrier()
    return TrainResult(step, epoch, metrics, last_path, best_path)


def _past(deadline: float | None, world: int, device: torch.device) -> bool:
    """Whether the time budget is spent; rank 0's clock decides for every rank."""
    if deadline is None:
        return False
    past = time.monotonic() > deadline
    if world == 1:  # no tensor, no device sync per step
        return past
    flag = torch.tensor([float(past)], device=device)
    dist.broadcast(flag, 0)
    return bool(flag.item())


def _cached(cfg: TrainConfig, nets, windows: WindowDataset, device) -> CachedInputDataset:
    """The windows with their segmentation inputs computed once by the frozen networks."""
    log.info("computing the segmentation inputs of %d windows once", len(windows))
    batch = cfg.optim.batch_size
    return cached_input_dataset(nets, cfg.model, windows, device, batch, cfg.data.num_workers)


def learning_rate(optim: OptimConfig, step: int, total_steps: int) -> float:
    """The rate of step `step` (0-based) of a run planned for `total_steps` (all epochs; a
    max_steps cap does not shorten the decay): a function of the step alone, so resuming is
    exact."""
    if optim.schedule == "constant":
        return optim.lr
    progress = min(step / max(total_steps, 1), 1.0)
    return optim.min_lr + 0.5 * (optim.lr - optim.min_lr) * (1 + math.cos(math.pi * progress))


def truncate_csv_log(path: Path, step: int) -> None:
    """Drop the rows of a CSV log past `step` (atomically), so that a run starting at `step`
    (0: afresh) does not follow rows of the run it replaces."""
    if not path.is_file():
        return
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    keep = [r for r in rows if int(r["step"]) <= step]
    if len(keep) == len(rows):
        return
    if not keep:
        path.unlink()
        return
    with atomic_open(path) as f:
        writer = csv.DictWriter(f, fieldnames=list(keep[0]))
        writer.writeheader()
        writer.writerows(keep)


def _append_csv(path: Path, row: dict) -> None:
    """Append a row to a CSV log whose header the first row wrote."""
    path.parent.mkdir(parents=True, exist_ok=True)
    new = not path.exists()
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)
