"""Where torch work runs: the device and the CPU threads (imported lazily: torch is heavy)."""

from __future__ import annotations


def set_torch_threads(n: int | None) -> None:
    if n:
        import torch

        torch.set_num_threads(int(n))


def resolve_device(device: str) -> str:
    if device != "auto":
        return device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"
