"""Milestone-builder inference speed: sentences per second on 2 CPU threads (bar: >= 500/s).

Usage: python bench/bench_tag.py [--model data/tag/model] [--root ../shared/alfred] [--split valid_unseen]
       [--n 4000] [--threads 2] [--precision bfloat16]
Times MilestoneBuilder.tag (tokenize, encoder, head, CRF decode, marginals) over real step sentences,
after one warm-up pass; prints wall-clock and CPU-time rates (the CPU rate is what one uncontended
core manages). Without a trained model it times a freshly initialised head of the default
configuration (the cost does not depend on the weights) and says so.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="data/tag/model")
    ap.add_argument("--root", default=os.environ.get("MTRACK_ALFRED", "../shared/alfred"))
    ap.add_argument("--split", default="valid_unseen")
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--precision", default=None, help="bfloat16 or float32 (default: the model's)")
    ap.add_argument("--batch-size", type=int, default=None)
    args = ap.parse_args()
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    # Passive OpenMP waits: on a shared, oversubscribed machine spinning threads cost 4x.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    import torch

    from stages.alfred import iter_split, locate
    from stages.tag.builder import MilestoneBuilder
    from stages.tag.labels import LABELS
    from stages.tag.model import TaggerConfig, TaggerHead, WordEncoder, resolve_encoder_dir
    from stages.tag.params import TagParams

    torch.set_num_threads(args.threads)
    sentences: list[str] = []
    for t in iter_split(locate(args.root), args.split):
        for a in t.annotations:
            sentences.extend(a.high_descs)
        if len(sentences) >= args.n:
            break
    sentences = sentences[: args.n]
    if (Path(args.model) / "model.pt").is_file():
        mb = MilestoneBuilder.load(args.model, precision=args.precision, batch_size=args.batch_size)
        what = f"trained model {args.model}"
    else:
        p = TagParams()
        enc = WordEncoder(resolve_encoder_dir(p.encoder), p.encoder_layers, p.max_tokens)
        cfg = TaggerConfig(p.encoder, enc.hidden_size, LABELS, head=p.head, lstm_hidden=p.lstm_hidden,
                           proj_dim=p.proj_dim, dropout=p.dropout, encoder_layers=p.encoder_layers,
                           max_tokens=p.max_tokens)
        mb = MilestoneBuilder(enc, TaggerHead(cfg), cfg, "cpu", args.precision or p.precision,
                              args.batch_size or p.encode_batch_size)
        what = "untrained head of the default configuration (no model found)"
    mb.tag(sentences[:512])  # warm-up
    t0, c0 = time.perf_counter(), time.process_time()
    out = mb.tag(sentences)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    rate = len(sentences) / dt
    n_ms = sum(len(m) for m in out)
    print(f"bench_tag: {what}; {len(sentences)} sentences of {args.split}; threads {args.threads}; "
          f"precision {mb.precision}; batch {mb.batch_size}")
    print(f"  {dt:.2f} s -> {rate:.0f} sentences/s ({n_ms} milestones); bar 500/s -> ratio {rate / 500:.2f}")
    # CPU seconds do not grow with other users' load: sentences per CPU-second is what one
    # uncontended core would manage, a floor for two threads on a quiet machine.
    print(f"  CPU {cpu:.2f} s (all threads) -> {len(sentences) / cpu:.0f} sentences per CPU-second; "
          f"ratio to the bar {len(sentences) / cpu / 500:.2f}")
    print(f"  torch threads {torch.get_num_threads()}, load average {os.getloadavg()[0]:.1f} "
          "(figures taken on a shared machine are pessimistic)")


if __name__ == "__main__":
    main()
