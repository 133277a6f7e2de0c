"""Where model weights come from, and a fast answer when they cannot come at all."""

from __future__ import annotations

import os
import socket
from pathlib import Path
from urllib.parse import urlparse

from vlmrm_exp.rewards.base import MissingWeights


def hub_offline_reason(timeout: float = 3.0) -> str | None:
    """Why the Hugging Face hub cannot be used right now, or None when it may be.

    HF_HUB_OFFLINE, or one quick TCP connect to the hub, so that a machine without network
    fails at once instead of after the hub client's retries (minutes)."""
    from huggingface_hub import constants

    if constants.HF_HUB_OFFLINE:
        return "HF_HUB_OFFLINE is set"
    if any(os.environ.get(k) for k in ("HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy")):
        return None  # behind a proxy only the download itself can tell
    url = urlparse(constants.ENDPOINT)
    try:
        socket.create_connection((url.hostname, url.port or 443), timeout=timeout).close()
    except OSError as e:
        return f"{url.hostname} is unreachable ({e.strerror or e})"
    return None


def missing_weights(model: str, reason: str) -> MissingWeights:
    return MissingWeights(
        f"rm.model={model}",
        reason,
        f"on a machine with network run `hf download {model}` (it fills the HF cache: HF_HOME / "
        "HF_HUB_CACHE, copy it over for offline use), or set rm.model=/path/to/a/local/model/dir",
    )


def check_hf_model(model: str) -> None:
    """Raise at once, not after a hub client's retries (or a server's start-up), when a hub id or
    local dir of a transformers model has neither its files on disk nor a reachable hub."""
    if Path(model).is_dir():
        if not (Path(model) / "config.json").is_file():
            raise missing_weights(model, "the directory has no config.json")
        return
    if Path(model).is_absolute() or model.startswith((".", "~")):
        raise missing_weights(model, "no such directory")
    from huggingface_hub import try_to_load_from_cache

    if isinstance(try_to_load_from_cache(model, "config.json"), str):
        return
    offline = hub_offline_reason()
    if offline:
        raise missing_weights(model, f"not in the HF cache and {offline}")
