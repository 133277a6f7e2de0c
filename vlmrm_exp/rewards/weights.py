"""Where model weights come from, and a fast answer when they cannot come at all."""

from __future__ import annotations

import os
import socket
from urllib.parse import urlparse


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
