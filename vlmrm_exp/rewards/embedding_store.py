"""Frame embeddings on disk, shared by the jobs of a sweep (``rm.embedding_store=<dir>``).

A prompt or alpha search scores the same frames in every job; only the text side (goal,
baseline) or alpha changes. The store keeps each frame's image embedding under a key of the
frame's bytes (``cache.frame_key``), and each prompt's text embedding under a key of its text, in a directory named by a hash of everything the embedding
depends on (the image side of the reward identity, ``identity.image_identity``, plus what the
model resolved when it was built), so jobs with another model, weights, precision or
preprocessing never read it: they get a directory of their own.

Concurrent writers (submitit jobs of one multirun, later sweeps) never touch a file another
process may read: each flush writes a new shard to a hidden temporary name and renames it into
place (``os.replace`` is atomic on POSIX), so a reader lists only complete shards. Two jobs that
embed the same frame at once both store it; readers keep the first shard's copy (shards sort by
the time they were written), so every reader of a directory agrees.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
import uuid
from pathlib import Path

import numpy as np

from vlmrm_exp.rewards.cache import frame_key

log = logging.getLogger("vlmrm_exp")

SHARD_SUFFIX = ".npz"  # complete shards; a write in progress ends in ".tmp" and starts with "."
IDENTITY_FILE = "identity.json"  # what the directory's embeddings depend on, for people reading it
# New embeddings are written once this many are pending (and at close): a landscape job writes
# one shard, a training run one per this many frames rather than one per step.
FLUSH_EVERY = 1024
REFRESH_S = 1.0  # the least time between two listings of the store by get()


def store_key(frame: np.ndarray) -> str:
    """A frame's key in the store: its shape and a hash of its bytes (``cache.frame_key``)."""
    shape, digest = frame_key(frame)
    return "x".join(map(str, shape)) + ":" + digest.hex()


def text_key(text: str) -> str:
    """A prompt's key in the store (its text tower's embedding): never a frame's (no shape, a prefix)."""
    return "text:" + hashlib.sha256(text.encode()).hexdigest()


def identity_digest(identity: dict) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()


def write_atomically(path: Path, write) -> None:
    """``write(file)`` to a hidden temporary file beside ``path``, flushed to disk, then renamed
    onto ``path``: another process sees either nothing or the whole file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class EmbeddingStore:
    """The embeddings of one image encoder (``identity``) under ``root``: ``get`` what is stored,
    ``put`` what was computed, ``flush`` (also at ``close``) to share it with other processes."""

    def __init__(self, root: str | Path, identity: dict):
        self.dir = Path(root).expanduser().resolve() / identity_digest(identity)[:32]
        self.dir.mkdir(parents=True, exist_ok=True)
        if not (self.dir / IDENTITY_FILE).is_file():
            text = json.dumps(identity, indent=1, sort_keys=True, default=str).encode()
            write_atomically(self.dir / IDENTITY_FILE, lambda f: f.write(text))
        self._rows: dict[str, np.ndarray] = {}  # key -> float32 (D,)
        self._shards: set[str] = set()  # shard files already read
        self._pending_keys: list[str] = []
        self._pending_rows: list[np.ndarray] = []
        self.refresh()

    def __len__(self) -> int:
        return len(self._rows)

    def refresh(self) -> None:
        """Read the shards other processes completed since the last look."""
        self._refreshed = time.monotonic()
        for path in sorted(self.dir.glob(f"[!.]*{SHARD_SUFFIX}")):
            if path.name in self._shards:
                continue
            with np.load(path, allow_pickle=False) as shard:
                keys, rows = shard["keys"], shard["embeddings"]
            for key, row in zip(keys.tolist(), rows):
                self._rows.setdefault(key, row)
            self._shards.add(path.name)

    def get(self, keys: list[str]) -> list[np.ndarray | None]:
        """The stored embedding of each key, or None; re-reads the directory if any is missing (a
        concurrent job may have stored it since), at most every REFRESH_S seconds: in training
        nearly every frame is new, and a directory listing per step would cost more than it finds."""
        now = time.monotonic()
        if any(k not in self._rows for k in keys) and now - self._refreshed >= REFRESH_S:
            self.refresh()
        return [self._rows.get(k) for k in keys]

    def put(self, keys: list[str], embeddings: np.ndarray) -> None:
        """Keep new float32 embeddings (N, D) in this process at once; write them at the next flush."""
        embeddings = np.asarray(embeddings, dtype=np.float32)
        for key, row in zip(keys, embeddings):
            if key not in self._rows:
                self._rows[key] = row
                self._pending_keys.append(key)
                self._pending_rows.append(row)
        if len(self._pending_keys) >= FLUSH_EVERY:
            self.flush()

    def flush(self) -> None:
        """Write the pending embeddings as one new shard (atomically; nothing if none are pending)."""
        if not self._pending_keys:
            return
        keys, rows = np.array(self._pending_keys), np.stack(self._pending_rows)
        # time first: shards sort in the order they were written
        name = f"{time.time_ns():020d}-{os.getpid()}-{uuid.uuid4().hex[:8]}{SHARD_SUFFIX}"
        write_atomically(self.dir / name, lambda f: np.savez(f, keys=keys, embeddings=rows))
        self._shards.add(name)
        self._pending_keys, self._pending_rows = [], []
        log.debug("embedding store: %d embeddings -> %s", len(keys), self.dir / name)

    def close(self) -> None:
        self.flush()
