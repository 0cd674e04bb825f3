"""Detector speed: inference frames/s at 300x300 (bar 10, goal 25) and the cost of a training step.

    .venv/bin/python bench/bench_detect.py [--checkpoint data/detect/model/checkpoint.pt]
        [--frames data/world/render/valid_unseen] [--n 100] [--threads 2] [--train-steps 5]

Frames come from a render split when one exists (else synthetic box-world frames of the same
size); the model is the checkpoint when one exists (else an untrained default model, with the
score cut lowered so the mask and reachability heads still run on a realistic number of boxes).
Besides wall-clock frames/s it prints CPU seconds per frame (process time): on a shared machine
wall time is pessimistic, and threads / CPU-s per frame estimates the rate on dedicated cores.

OpenMP's wait policy is fixed when torch loads, so ``--wait-policy both`` (the default) times
inference in two child processes side by side: PASSIVE (idle threads sleep; what ``evaluate``
sets, whose worker processes share the cores) and libgomp's default (spin briefly, then sleep;
what ``detect``, ``detect score`` and ``detect train`` keep).
Training steps are timed under the default policy only.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

POLICIES = {"passive": "PASSIVE", "default": None}


def side_by_side(argv: list[str], train_steps: int) -> None:
    """Run this script once per wait policy in a fresh process and print both rates and their ratio."""
    fps = {}
    for name, value in POLICIES.items():
        env = dict(os.environ)
        env.pop("OMP_WAIT_POLICY", None)
        if value is not None:
            env["OMP_WAIT_POLICY"] = value
        steps = train_steps if name == "default" else 0
        out = subprocess.run(
            [sys.executable, __file__, *argv, "--wait-policy", name, "--train-steps", str(steps)],
            env=env, check=True, capture_output=True, text=True,
        ).stdout
        print(f"== OpenMP wait policy: {value or 'libgomp default'}")
        print(out, end="")
        m = re.search(r"inference: ([0-9.]+) frames/s", out)
        fps[name] = float(m.group(1)) if m else float("nan")
    print(f"inference frames/s, default / PASSIVE wait policy: {fps['default']:.1f} / {fps['passive']:.1f} "
          f"= {fps['default'] / fps['passive']:.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=Path("data/detect/model/checkpoint.pt"))
    ap.add_argument("--frames", type=Path, default=Path("data/world/render/valid_unseen"))
    ap.add_argument("--n", type=int, default=100, help="frames to time")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--batch", type=int, default=1, help="frames per predict() call (agents call with 1)")
    ap.add_argument("--score-thresh", type=float, default=0.3)
    ap.add_argument("--train-steps", type=int, default=5, help="training steps to time (0 = skip)")
    ap.add_argument("--params", default="params.yaml", help="params.yaml whose detect inference settings and train recipe the bench uses")
    ap.add_argument("--wait-policy", choices=["both", *POLICIES], default="both",
                    help="OpenMP wait policy: both side by side (child processes), passive, or libgomp's default")
    args = ap.parse_args()
    if args.wait_policy == "both":
        rest = [f"--{k.replace('_', '-')}={v}" for k, v in vars(args).items() if k not in ("train_steps", "wait_policy")]
        side_by_side(rest, args.train_steps)
        return
    value = POLICIES[args.wait_policy]
    if value is None:
        os.environ.pop("OMP_WAIT_POLICY", None)
    else:
        os.environ["OMP_WAIT_POLICY"] = value

    import numpy as np
    import torch

    from stages.detect.data import DetectionDataset, class_list
    from stages.detect.model import MaskRCNNConfig, build_model
    from stages.detect.predictor import DetectorPredictor
    from stages.detect.synthetic import SyntheticFrames

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    if args.frames.is_dir() and any(args.frames.glob("shard_*.npz")):
        from stages.detect.shards import ShardFrames

        source, where = ShardFrames(args.frames), str(args.frames)
    else:
        source, where = SyntheticFrames(max(args.n, 8), seed=0, size=300), "synthetic 300x300 frames"
    if args.checkpoint.exists():
        from stages.detect.checkpoint import load_model

        model, classes, ckpt = load_model(args.checkpoint)
        what = f"{args.checkpoint} (step {ckpt['step']}, {model.config.backbone})"
        thresh = args.score_thresh
    else:
        classes = class_list(source.object_types())
        cfg = MaskRCNNConfig()
        cfg.box_score_thresh = 0.0
        model, what, thresh = build_model(cfg, len(classes)), "untrained default model (no checkpoint)", 0.0
    from stages.detect.params import DetectParams
    from stages.params import load_section

    # The inference settings `mtrack detect` uses (params.yaml detect: NMS, refine, mask rescoring, mask cut).
    p = load_section(DetectParams, "detect", args.params)
    predictor = DetectorPredictor(model, classes, score_thresh=thresh, mask_thresh=p.mask_thresh,
                                  nms_thresh=p.nms_thresh, mask_rescore=p.mask_rescore, refine=p.refine)
    step = max(1, len(source) // args.n)
    frames = [source[i * step % len(source)].rgb for i in range(args.n)]
    h, w = frames[0].shape[:2]

    predictor.predict(frames[:2])  # warm-up (allocations, oneDNN kernels)
    n_det = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(0, len(frames), args.batch):
        n_det += sum(len(d) for d in predictor.predict(frames[i : i + args.batch]))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    fps = len(frames) / wall
    print(f"model: {what}; frames: {len(frames)} from {where} ({w}x{h}); threads {args.threads}, batch {args.batch}; "
          f"score cut {thresh}, NMS {predictor.nms_in_use}, refine {p.refine}, mask rescoring {p.mask_rescore}")
    print(f"inference: {fps:.1f} frames/s wall ({1000 * wall / len(frames):.1f} ms/frame), "
          f"{n_det / len(frames):.1f} detections/frame")
    print(f"  bar 10 frames/s: ratio {fps / 10:.2f}; goal 25 frames/s: ratio {fps / 25:.2f}")
    per = cpu / len(frames)
    print(f"  CPU time {1000 * per:.1f} ms/frame -> at most {args.threads / per:.1f} frames/s on "
          f"{args.threads} dedicated cores (the wall figure is pessimistic on a shared machine)")

    if args.train_steps > 0:
        from stages.detect.data import collate
        from stages.detect.engine import backbone_precision
        from stages.detect.transforms import train_transforms

        # The recipe's own batch, crop, augmentation and precision (params.yaml detect.train).
        tp = p.train
        ds = DetectionDataset(source, classes, p.min_pixels,
                              train_transforms(tp.flip, tp.jitter, crop=tp.crop, min_pixels=p.min_pixels))
        model.train()
        opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
        bs = tp.batch_size
        batches = [collate([ds[(s * bs + k) * step % len(ds)] for k in range(bs)]) for s in range(args.train_steps + 1)]
        walls, cpus = [], []
        for s, (images, targets) in enumerate(batches):
            t0, c0 = time.perf_counter(), time.process_time()
            with backbone_precision(model, tp.precision):
                loss = sum(model(images, targets).values())
            opt.zero_grad()
            loss.backward()
            opt.step()
            if s > 0:  # the first step warms up
                walls.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
        sw, sc = float(np.mean(walls)), float(np.mean(cpus))
        print(f"training step (batch {bs}, crop {tp.crop}, {tp.precision}): {sw:.2f} s wall, {sc:.2f} CPU-s -> about "
              f"{int(3600 / max(sc / args.threads, 1e-9))} steps per hour on {args.threads} dedicated cores "
              f"(if the threads scale), {int(3600 / sw)} at this machine's current load")


if __name__ == "__main__":
    main()
