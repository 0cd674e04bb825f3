"""Benchmark: ``mtrack prepare`` over all of ../shared/alfred — wall time and peak RSS against the bars
(<= 60 s, <= 2 GB on the 2-core machine). Runs the real CLI in a child process."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ALFRED = Path(os.environ.get("MTRACK_ALFRED", REPO.parent / "shared" / "alfred"))


def main() -> int:
    if not (ALFRED / "json_2.1.0").is_dir():
        print(f"bench_prepare: skipped, no ALFRED copy at {ALFRED}")
        return 0
    mtrack = Path(sys.executable).parent / "mtrack"
    with tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "MTRACK_PROGRESS": "0"}
        t0 = time.perf_counter()
        proc = subprocess.run([str(mtrack), "prepare", "--alfred", str(ALFRED), "--out", out],
                              env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            print(proc.stdout, proc.stderr)
            return proc.returncode
        n = sum(1 for _ in (ALFRED / "json_2.1.0").glob("*/*/*/traj_data.json"))
    rss_gb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024**2  # KiB on Linux
    print(f"prepare: {n} trajectories in {wall:.1f} s wall (bar 60 s, ratio {60 / wall:.1f}x under), "
          f"peak RSS {rss_gb:.2f} GB (bar 2 GB), {n / wall:.0f} trajectories/s, {os.cpu_count()} cores")
    return 0 if wall <= 60 and rss_gb <= 2 else 1


if __name__ == "__main__":
    sys.exit(main())
