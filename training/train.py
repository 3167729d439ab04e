"""Training loop: Adam, one mesh per step with a random subset of its triangles.

Per epoch every training mesh is visited once in random order; the learning rate
decays by ``lr_decay`` per epoch; after each epoch the validation split is
evaluated on all faces and the checkpoint with the lowest validation mean angle
error is kept (``best.pt``; ``last.pt`` is the latest). Losses go to ``log.csv``
(per epoch), ``steps.csv`` (running train loss) and ``log.json``.

Under ``torchrun`` (WORLD_SIZE set) the model is wrapped in DistributedDataParallel
(NCCL on GPUs, gloo on CPU) and each process takes its share of the meshes; only
rank 0 validates and writes files. Otherwise it is a plain single process.
"""
from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from tqdm import tqdm

from core.fields.frame_field import matched_errors, summarize_errors
from core.learned.config import NetworkConfig, named_config
from core.learned.network import FrameFieldNet, num_parameters
from training.grow import load_grown
from training.losses import FrameLoss
from training.samples import SampleCache, augment, manifest_hash, split_files

CHECKPOINT_FORMAT = "quadfield.checkpoint/1"


@dataclass
class TrainOptions:
    data: str
    val_data: str | None = None
    out: str = "runs/default"
    config: str = "small"
    epochs: int = 20
    loss: str = "vm-rel"
    kappa: float = 1.0
    size_weight: float = 1.0
    lr: float = 6.25e-5
    lr_decay: float = 0.95
    faces_per_step: int = 3000
    rotate_degrees: float = 0.0
    no_global: bool = False
    no_local: bool = False
    spiral_reference: tuple[float, float, float] | None = None
    local_frame: bool = False
    #: hidden widths of the MLP head (default: the config's); with ``init`` a narrower head is grown
    head_widths: tuple[int, ...] | None = None
    #: more dataset directories whose train splits are added to ``data``'s
    extra_data: tuple[str, ...] = ()
    init: str | None = None
    max_train: int | None = None
    max_steps: int | None = None
    epoch_steps: int | None = None
    threads: int = 1
    seed: int = 0
    progress: bool = True
    extra: dict = field(default_factory=dict)


def _dist_env() -> tuple[int, int, torch.device]:
    """(rank, world size, device); initialises the process group under torchrun."""
    if "WORLD_SIZE" not in os.environ or int(os.environ["WORLD_SIZE"]) <= 1:
        return 0, 1, torch.device("cuda" if torch.cuda.is_available() else "cpu")
    use_cuda = torch.cuda.is_available()
    dist.init_process_group(backend="nccl" if use_cuda else "gloo")
    rank = dist.get_rank()
    if use_cuda:
        local = int(os.environ.get("LOCAL_RANK", 0))
        torch.cuda.set_device(local)
        return rank, dist.get_world_size(), torch.device("cuda", local)
    return rank, dist.get_world_size(), torch.device("cpu")


def save_checkpoint(path: Path, model: FrameFieldNet, metrics: dict, data_hash: str, options: TrainOptions, epoch: int, step: int) -> None:
    """Config, weights, manifest hash and metrics; plain types and tensors only (weights_only loads)."""
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    opts = {k: v for k, v in asdict(options).items() if k != "extra"}
    torch.save(
        {
            "format": CHECKPOINT_FORMAT,
            "config": model.config.to_dict(),
            "state_dict": state,
            "manifest_sha256": data_hash,
            "metrics": {k: float(v) for k, v in metrics.items()},
            "train_options": opts,
            "epoch": int(epoch),
            "step": int(step),
        },
        path,
    )


@torch.no_grad()
def validate(model: FrameFieldNet, files: list[Path], cache: SampleCache, loss_fn: FrameLoss, device) -> dict:
    """Loss and Table-1 angle metrics over all faces of the given samples."""
    model.eval()
    losses, errs = [], {"angle_deg": [], "rel_size": [], "abs_size": []}
    for path in files:
        s = cache.try_get(path)
        if s is None:
            continue
        pred = model(s.mesh.to(device)).cpu()
        losses.append(float(loss_fn(pred, s.target)))
        e = matched_errors(pred[:, :2].double().numpy(), pred[:, 2:].double().numpy(), s.target[:, :2].double().numpy(), s.target[:, 2:].double().numpy())
        for k in errs:
            errs[k].append(e[k])
    model.train()
    if not losses:
        return {}
    summary = summarize_errors({k: np.concatenate(v) for k, v in errs.items()})
    summary["loss"] = float(np.mean(losses))
    return summary


def train(options: TrainOptions) -> dict:
    """Run training; returns the best validation metrics (rank 0) and writes the run folder.

    Every rank runs the same epochs and steps and stops at the same ``max_steps``; only rank 0
    validates and writes files.
    """
    torch.set_num_threads(max(1, options.threads))
    rank, world, device = _dist_env()
    torch.manual_seed(options.seed + rank)
    gen = torch.Generator().manual_seed(options.seed + rank)
    rng = np.random.default_rng(options.seed + rank)
    config, model, net = _build_model(options, device, world)
    loss_fn = FrameLoss.named(options.loss, options.kappa, options.size_weight)
    opt = torch.optim.Adam(model.parameters(), lr=options.lr, betas=(0.9, 0.999))
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=options.lr_decay)
    cache = SampleCache(config.spiral_length, config.spiral_reference)
    run = _RunLog(Path(options.out), options, config, model, world) if rank == 0 else None
    step = 0
    try:
        for epoch in range(1, options.epochs + 1):
            train_files, val_files = _epoch_files(options)
            order = _epoch_order(rng, len(train_files), options, rank, world)
            step, train_loss = _train_epoch(net, loss_fn, opt, cache, gen, config, options, device, train_files, order, step, epoch, run)
            sched.step()
            if run is not None:
                run.end_epoch(model, loss_fn, cache, device, epoch, step, train_loss, opt.param_groups[0]["lr"], train_files, val_files)
            if options.max_steps and step >= options.max_steps:
                break  # on every rank: a rank that went on would wait for the others in its next all-reduce
    finally:
        if run is not None:
            run.close()
        if world > 1:
            dist.destroy_process_group()
    return run.best if run is not None else {"mean_angle_deg": math.inf}


def _build_model(options: TrainOptions, device: torch.device, world: int) -> tuple[NetworkConfig, FrameFieldNet, nn.Module]:
    """The named network with the options' overrides, optionally grown from ``init``; DDP-wrapped on several ranks."""
    overrides = {}
    if options.no_global:
        overrides["use_global"] = False
    if options.no_local:
        overrides["use_local"] = False
    if options.local_frame:
        overrides["local_frame"] = True
    if options.spiral_reference is not None:
        overrides["spiral_reference"] = tuple(float(c) for c in options.spiral_reference)
    if options.head_widths:
        overrides["head_widths"] = tuple(int(w) for w in options.head_widths)
    config = named_config(options.config, **overrides)
    model = FrameFieldNet(config)
    if options.init:
        ckpt = torch.load(options.init, map_location="cpu", weights_only=True)
        load_grown(model, ckpt["state_dict"])
    model.to(device)
    if world == 1:
        return config, model, model
    from torch.nn.parallel import DistributedDataParallel

    return config, model, DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)


def _epoch_files(options: TrainOptions) -> tuple[list[Path], list[Path]]:
    """(train, val) sample files, read anew each epoch: the dataset may still be growing."""
    if options.val_data:
        train_files, val_files = split_files(options.data, "train"), split_files(options.val_data, "val")
    else:
        train_files, val_files = _split_for_training(options.data)
    for extra in options.extra_data:
        train_files = train_files + split_files(extra, "train")
    if options.max_train:
        train_files = train_files[: options.max_train]
    if not train_files:
        raise FileNotFoundError(f"no training samples found under {options.data}")
    return train_files, val_files


def _epoch_order(rng: np.random.Generator, n: int, options: TrainOptions, rank: int, world: int) -> np.ndarray:
    """This rank's sample indices for one epoch: a permutation (repeated to ``epoch_steps``), an equal share per rank."""
    order = rng.permutation(n)
    if options.epoch_steps:
        reps = -(-options.epoch_steps * world // n)
        order = np.concatenate([rng.permutation(n) for _ in range(reps)])[: options.epoch_steps * world]
    if world > 1:  # equal share per process so every rank takes the same number of steps
        per = len(order) // world
        order = order[rank * per : (rank + 1) * per]
    return order


def _train_epoch(net, loss_fn, opt, cache, gen, config, options, device, train_files, order, step, epoch, run) -> tuple[int, float]:
    """One pass over ``order``; returns the step count after it and the mean training loss."""
    running, count = 0.0, 0
    bar = tqdm(order, desc=f"epoch {epoch}", disable=not (options.progress and run is not None), leave=False)
    for idx in bar:
        s = cache.try_get(train_files[idx])
        if s is None:
            continue
        mesh = augment(s, options.rotate_degrees, gen, config.spiral_reference).to(device)
        ids = torch.randperm(s.mesh.num_faces, generator=gen)[: options.faces_per_step]
        loss = loss_fn(net(mesh, ids.to(device)), s.target[ids].to(device))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        running += float(loss.detach())
        count += 1
        if run is not None and step % 20 == 0:
            bar.set_postfix(loss=f"{running / count:.4f}")
            run.step(step, epoch, running / count)
        if options.max_steps and step >= options.max_steps:
            break
    return step, running / max(count, 1)


class _RunLog:
    """Rank 0's files: options.json, steps.csv, log.json/csv, last.pt and best.pt, and the best metrics so far."""

    def __init__(self, out: Path, options: TrainOptions, config: NetworkConfig, model: FrameFieldNet, world: int):
        self.out, self.options = out, options
        out.mkdir(parents=True, exist_ok=True)
        described = {**asdict(options), "network": config.to_dict(), "parameters": num_parameters(model), "world_size": world}
        (out / "options.json").write_text(json.dumps(described, indent=2))
        self.log: list[dict] = []
        self.best: dict = {"mean_angle_deg": math.inf}
        self.best_val_files: list[Path] = []
        self.started = time.time()
        self.steps_csv = open(out / "steps.csv", "a", newline="")
        if self.steps_csv.tell() == 0:
            self.steps_csv.write("step,epoch,loss,seconds\n")

    def step(self, step: int, epoch: int, loss: float) -> None:
        self.steps_csv.write(f"{step},{epoch},{loss:.6f},{time.time() - self.started:.1f}\n")
        self.steps_csv.flush()

    def end_epoch(self, model, loss_fn, cache, device, epoch, step, train_loss, lr, train_files, val_files) -> None:
        """Validate, log the epoch, write last.pt and (when it is the best) best.pt."""
        metrics = validate(model, val_files, cache, loss_fn, device) if val_files else {}
        if val_files != self.best_val_files:
            # a new validation set (the dataset grew): earlier scores are not comparable
            self.best, self.best_val_files = {"mean_angle_deg": math.inf}, val_files
        record = {"epoch": epoch, "step": step, "train_loss": train_loss, "lr": lr,
                  "seconds": round(time.time() - self.started, 1), "train_samples": len(train_files), "val_samples": len(val_files),
                  **{f"val_{k}": v for k, v in metrics.items()}}
        self.log.append(record)
        _write_logs(self.out, self.log)
        # one manifest hash per dataset, "+"-joined when extra datasets were added
        data_hash = "+".join(manifest_hash(d) for d in (self.options.data, *self.options.extra_data))
        save_checkpoint(self.out / "last.pt", model, metrics, data_hash, self.options, epoch, step)
        if metrics and metrics["mean_angle_deg"] < self.best["mean_angle_deg"]:
            self.best = {**metrics, "epoch": epoch, "step": step}
            save_checkpoint(self.out / "best.pt", model, metrics, data_hash, self.options, epoch, step)
        print(json.dumps(record), flush=True)

    def close(self) -> None:
        self.steps_csv.close()


def _split_for_training(data: str) -> tuple[list[Path], list[Path]]:
    """(train, val) files; while the val split is still empty, the last training subject is held out."""
    train_files, val_files = split_files(data, "train"), split_files(data, "val")
    if val_files or len(train_files) < 2:
        return train_files, val_files
    last = train_files[-1].name.rsplit("-p", 1)[0]
    held = [f for f in train_files if f.name.rsplit("-p", 1)[0] == last]
    if len(held) == len(train_files):
        return train_files, []
    return [f for f in train_files if f not in held], held


def _write_logs(out: Path, log: list[dict]) -> None:
    (out / "log.json").write_text(json.dumps(log, indent=2))
    keys = list(dict.fromkeys(k for r in log for k in r))
    with open(out / "log.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(log)
