"""What ``precision: auto`` means on this machine: bfloat16 only where the hardware computes it.

On CPUs without AVX-512 BF16 or AMX, oneDNN emulates bfloat16, and autocast then costs several
times over instead of saving (docs/history.md). ``auto`` therefore picks bfloat16 on CPUs with
native support and float32 elsewhere; the resolved value is what checkpoints and caches record.
"""

from __future__ import annotations

PRECISIONS = ("auto", "bfloat16", "float32")


def native_bfloat16(device: str = "cpu") -> bool:
    """Whether ``device`` computes bfloat16 natively (CPU: AVX-512 BF16 or AMX; CUDA: Ampere or later)."""
    import torch  # here, not at import: params load before a command has chosen its OpenMP policy

    kind = torch.device(device).type
    if kind == "cpu":
        checks = (getattr(torch.cpu, "_is_avx512_bf16_supported", None), getattr(torch.cpu, "_is_amx_tile_supported", None))
        return any(bool(c()) for c in checks if c is not None)
    if kind == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    return False


def resolve(precision: str, device: str = "cpu", where: str = "precision") -> str:
    """``precision`` with "auto" replaced by "bfloat16" or "float32" for ``device``."""
    if precision not in PRECISIONS:
        raise ValueError(f"{where} is {precision!r}, expected one of {', '.join(PRECISIONS)}")
    if precision != "auto":
        return precision
    return "bfloat16" if native_bfloat16(device) else "float32"
