"""torch's intra-op thread count, set in one place for every stage that trains or infers."""

from __future__ import annotations


def set_threads(n: int) -> None:
    """Run torch's intra-op work on ``n`` threads; 0 leaves torch's default (one per core)."""
    if n > 0:
        import torch  # here, not at import: a command chooses its OpenMP policy before torch loads

        torch.set_num_threads(n)
