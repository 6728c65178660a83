"""Segmentation-stage inputs computed once per run (`cache_inputs: true`).

The segmentation stage freezes the depth, pose and flow networks, so what they feed the
segmentation net for a window, [S_mc, F_e], is the same at every step; recomputing it (for the
window, its time reversal and the previous windows of the memory) is about half the compute of
a lite step on a CPU. With the cache, every window's inputs are computed once on the
unaugmented model grid, and each sample resamples them with its augmentation (scale, crop,
flip; the flow scaled with the grid and mirrored), as `WindowDataset` resamples the masks.

Not the paper's recipe: there the frozen networks see the augmented window, here the
augmentation comes after them. Without augmentation (validation, the last epochs) both give the
same inputs.
"""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np
import torch
from torch import Tensor, nn
from torch.utils.data import DataLoader, Dataset, Subset

from evmoseg.data.windows_dataset import (
    SampleTransform,
    WindowDataset,
    resample,
    resample_flow,
)
from evmoseg.models import ModelConfig
from evmoseg.pipeline import segmentation_input


@torch.no_grad()
def compute_inputs(
    nets: Mapping[str, nn.Module],
    model: ModelConfig,
    windows: WindowDataset,
    device: torch.device,
    batch_size: int,
    num_workers: int,
) -> dict[str, Tensor]:
    """The segmentation inputs of every window of `windows` (with stacks, no augmentation):
    seg_input, seg_input_rev (N, C, H, W) float32 on the CPU and, with history, the memory's
    inputs as prev_index (N, history) int64 rows of seg_input (consecutive windows share them,
    so each is stored once) or, from N on, of prev_extra (M * history, C, H, W): the memory
    inputs of the M windows whose previous windows are not all windows of the list (before the
    recording starts: an empty stack). The networks must be in eval mode (they are frozen)."""
    if windows.augment:
        raise ValueError("the cached inputs are computed on unaugmented windows")
    history = windows.config.history

    def inputs(stack: Tensor, K: Tensor) -> Tensor:
        return segmentation_input(nets, model, stack.to(device), K).seg_input.float().cpu()

    def run(dataset: Dataset, keys: tuple[str, ...]) -> list[Tensor]:
        parts: list[list[Tensor]] = [[] for _ in keys]
        for batch in DataLoader(dataset, batch_size, shuffle=False, num_workers=num_workers):
            K = batch["K"].to(device)
            for key, part in zip(keys, parts, strict=True):
                stacks = batch[key]  # (B, Nb, H, W), prev_stacks (B, history, Nb, H, W)
                x = [inputs(s, K) for s in stacks.unbind(1)] if stacks.ndim == 5 else None
                part.append(torch.stack(x, 1) if x else inputs(stacks, K))
        return [torch.cat(part) for part in parts]

    own = windows.config.model_copy(update={"history": 0})
    current = WindowDataset(
        windows.paths,
        own,
        windows.seed,
        windows.masks,
        frozenset(),
        counts=windows.counts,
    )
    fwd, rev = run(current, ("stack", "stack_rev"))
    out = {"seg_input": fwd, "seg_input_rev": rev}
    if not history:
        return out
    span = windows.config.window_ms * 1000
    at = {(w.seq, w.t0_us): i for i, w in enumerate(windows.windows)}
    earlier = [
        [at.get((w.seq, w.t0_us - k * span)) for k in range(history, 0, -1)]
        for w in windows.windows
    ]
    n = len(windows)
    missing = [i for i, js in enumerate(earlier) if None in js]
    extra = torch.zeros((0, *fwd.shape[1:]))
    if missing:
        (extra,) = run(Subset(windows, missing), ("prev_stacks",))  # (M', history, C, H, W)
        extra = extra.flatten(0, 1)
    row = {i: r for r, i in enumerate(missing)}  # window -> its history rows in extra
    index = torch.tensor(
        [
            [n + row[i] * history + k if j is None else j for k, j in enumerate(js)]
            for i, js in enumerate(earlier)
        ],
        dtype=torch.long,
    ).reshape(n, history)
    out["prev_index"], out["prev_extra"] = index, extra
    return out


def resample_input(x: Tensor, tf: SampleTransform, has_flow: bool) -> Tensor:
    """(C, H, W) segmentation input on the model grid -> (C, height, width) of the sample; the
    last two channels are the flow (px) when has_flow."""
    a = x.numpy()
    n = a.shape[0] - 2 if has_flow else a.shape[0]
    out = [resample(np.ascontiguousarray(a[c]), tf, cv2.INTER_LINEAR) for c in range(n)]
    if has_flow:
        flow = resample_flow(np.ascontiguousarray(a[n:].transpose(1, 2, 0)), tf, cv2.INTER_LINEAR)
        out.extend(flow.transpose(2, 0, 1))
    return torch.from_numpy(np.stack(out).astype(np.float32))


class CachedInputDataset(Dataset):
    """`windows` (built with stacks=False: masks, K, times) with the cached inputs of each
    window attached, resampled by the sample's augmentation."""

    def __init__(self, windows: WindowDataset, inputs: dict[str, Tensor], has_flow: bool):
        if windows.stacks:
            raise ValueError("the windows of cached inputs come without stacks")
        for key, value in inputs.items():
            if key != "prev_extra" and len(value) != len(windows):
                raise ValueError(f"{key}: {len(value)} cached windows for {len(windows)}")
        self.windows, self.inputs, self.has_flow = windows, inputs, has_flow

    def __len__(self) -> int:
        return len(self.windows)

    def set_epoch(self, epoch: int) -> None:
        self.windows.set_epoch(epoch)

    @property
    def augment(self) -> bool:
        return self.windows.augment

    @augment.setter
    def augment(self, on: bool) -> None:
        self.windows.augment = on

    def _input(self, row: int) -> Tensor:
        """(C, H, W) cached input of a row of prev_index: seg_input, then prev_extra."""
        own = self.inputs["seg_input"]
        return own[row] if row < len(own) else self.inputs["prev_extra"][row - len(own)]

    def __getitem__(self, index: int) -> dict[str, Tensor]:
        sample = self.windows[index]
        x = {k: self.inputs[k][index] for k in ("seg_input", "seg_input_rev")}
        if "prev_index" in self.inputs:  # (history, C, H, W), oldest first
            rows = self.inputs["prev_index"][index].tolist()
            x["prev_seg_inputs"] = torch.stack([self._input(r) for r in rows])
        if not self.windows.augment:
            return {**sample, **x}
        tf = self.windows.model_grid_transform(index)
        for key, value in x.items():
            if key == "prev_seg_inputs":
                sample[key] = torch.stack([resample_input(p, tf, self.has_flow) for p in value])
            else:
                sample[key] = resample_input(value, tf, self.has_flow)
        return sample


def cached_input_dataset(
    nets: Mapping[str, nn.Module],
    model: ModelConfig,
    windows: WindowDataset,
    device: torch.device,
    batch_size: int,
    num_workers: int,
) -> CachedInputDataset:
    """`windows` (with stacks, any augmentation) as a CachedInputDataset: the inputs computed
    once on an unaugmented copy, the samples without stacks."""
    plain = WindowDataset(
        windows.paths,
        windows.config.model_copy(
            update={"augment": windows.config.augment.model_copy(update={"enabled": False})}
        ),
        windows.seed,
        windows.masks,
        frozenset(),
        counts=windows.counts,
    )
    inputs = compute_inputs(nets, model, plain, device, batch_size, num_workers)
    samples = WindowDataset(
        windows.paths,
        windows.config,
        windows.seed,
        windows.masks,
        windows.load,
        stacks=False,
        counts=windows.counts,
    )
    return CachedInputDataset(samples, inputs, model.use_flow)
