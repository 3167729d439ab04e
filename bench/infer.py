"""Benchmark: learned-field inference on a 16k-face body against the curvature baseline, same run.

    .venv/bin/python bench/infer.py [--faces 16000] [--checkpoint models/default.pt] [--threads 1] [--repeats 3]

Prints, for one MakeHuman body remesh with about ``--faces`` triangles: the time of
``learned_field`` (resample to the network's resolution, spirals and network on the mesh and its mirror
image, smoothing, transfer back) and its parts, the same without the mirror pass, the same with the self-agreement check that method=auto adds (two more network
passes, core.learned.self_agreement), the time of ``curvature_field`` on the same mesh, and the ratio; then
the time of one training step (small config, 16k faces, 4000 sampled faces) against the
paper config's step on the same mesh. Medians of ``--repeats`` runs after one warm-up.
"""
from __future__ import annotations

import argparse
import time

import torch
from timing import median_seconds


def _train_step_seconds(config: str, V, F, repeats: int) -> float:
    from core.learned.config import named_config
    from core.learned.network import FrameFieldNet, prepare
    from training.losses import FrameLoss

    mi = prepare(V, F)
    target = torch.full((len(F), 4), 0.01)
    model = FrameFieldNet(named_config(config))
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    loss_fn = FrameLoss.named("vm-rel")

    def step():
        ids = torch.randperm(len(F))[:4000]
        loss = loss_fn(model(mi, ids), target[ids])
        opt.zero_grad()
        loss.backward()
        opt.step()

    return median_seconds(step, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=16000)
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    from core.fields.curvature import curvature_field
    from core.fields.smoothing import smooth_frames
    from core.learned.infer import SMOOTHING_PASSES, SMOOTHING_WEIGHT, learned_field, load_checkpoint, predict, resample_for_network, transfer
    from core.learned.orientation import resolve_axes
    from core.mesh import validate
    from training.expert_body import body_triangles

    mesh = validate(*body_triangles(args.faces))
    model, meta = load_checkpoint(args.checkpoint)
    print(f"mesh: {mesh.num_faces} faces; checkpoint {meta['path']} ({meta['parameters']} parameters, "
          f"network resolution {model.config.target_faces} faces); torch threads {args.threads}")

    parts: dict[str, float] = {}

    def timed_parts():
        ta = time.perf_counter()
        resolve_axes(mesh)
        t0 = time.perf_counter()
        V, F = resample_for_network(mesh, model.config.target_faces)
        t1 = time.perf_counter()
        u, v = predict(model, V, F)
        t2 = time.perf_counter()
        u, v = smooth_frames(V, F, u, v, SMOOTHING_PASSES, SMOOTHING_WEIGHT)
        t3 = time.perf_counter()
        field = transfer(V, F, u, v, mesh)
        t4 = time.perf_counter()
        if mesh.num_faces > len(F):  # a finer input is smoothed again after the transfer
            smooth_frames(mesh.vertices, mesh.faces, field.u, field.v, SMOOTHING_PASSES, SMOOTHING_WEIGHT)
        t5 = time.perf_counter()
        parts.update(orientation=t0 - ta, resample=t1 - t0, network=t2 - t1, transfer=t4 - t3, smoothing=(t3 - t2) + (t5 - t4))

    timed_parts()
    learned = median_seconds(lambda: learned_field(mesh, args.checkpoint), args.repeats)
    single = median_seconds(lambda: learned_field(mesh, args.checkpoint, mirror=False), args.repeats)
    checked = median_seconds(lambda: learned_field(mesh, args.checkpoint, self_check=True), args.repeats)
    curvature = median_seconds(lambda: curvature_field(mesh), args.repeats)
    print(f"learned_field   {learned:7.3f} s  (median, axes estimated; one first run's parts: orientation "
          f"{parts['orientation']:.3f}, resample {parts['resample']:.3f}, "
          f"spirals+network of both passes {parts['network']:.3f}, smoothing {parts['smoothing']:.3f}, transfer {parts['transfer']:.3f})")
    print(f"learned_field without the mirror pass: {single:.3f} s (median; learned_field {learned / single:.2f}x it)")
    print(f"learned_field, self-checked as method=auto runs it: {checked:.3f} s (median; {checked / learned:.2f}x learned_field)")
    print(f"curvature_field {curvature:7.3f} s")
    print(f"ratio learned / curvature: {learned / curvature:.2f}   goal: learned <= 1 s -> {'met' if learned <= 1.0 else 'NOT met'}")

    V, F = mesh.vertices, mesh.faces
    small = _train_step_seconds("small", V, F, args.repeats)
    paper = _train_step_seconds("paper", V, F, args.repeats)
    print(f"training step, {len(F)} faces, 4000 sampled: small {small:.3f} s, paper {paper:.3f} s, ratio small / paper {small / paper:.2f}")


if __name__ == "__main__":
    main()
