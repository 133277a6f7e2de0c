"""Checkpoints and exact resume: one atomic ``checkpoint.zip`` in the run dir.

What a checkpoint holds: the SB3 model (policy, optimisers, step and update counters, and its
collection state: last observations, episode starts, episode-info buffers), the replay buffer
(off-policy), and a ``run_state.Snapshot`` of the rest: VecNormalize, the RNG states, every
sub-env mid-episode (simulator, goal, RNG, wrapper counters), the reward wrapper's and the
reward model's ``state()``, and every callback's ``state()`` (see vlmrm_exp/learn/run_state.py).

When and at which point of the run one is written: vlmrm_exp/learn/checkpointer.py.

Resume: running again with the same run dir loads it; ``learn`` continues with the remaining
steps from exactly that point, episodes in flight included, so the resumed run ends bitwise
equal to an uninterrupted one (``torch_threads: 1``), but for the one exception the
checkpointer describes (a reward model lost inside an off-policy step).
The file is written to a temp file, verified, then ``os.replace``d over the old one, so a crash
mid-write never leaves a broken checkpoint.

A file that cannot be read raises ``CheckpointError``; the exit codes are in vlmrm_exp/errors.py.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
import time
import zipfile
from pathlib import Path

from vlmrm_exp import compat
from vlmrm_exp.learn import run_state

CHECKPOINT_NAME = "checkpoint.zip"
FORMAT_VERSION = 4  # 3: the whole resume identity instead of a list of keys; 4: its scoring node
# What a resumed run must share with its checkpoint besides the reward's identity: what the
# learner was built with. Anything else (total_timesteps, devices, logging) may change.
RUN_NODES = ("algo", "seed", "n_envs")


def resume_identity(cfg) -> dict:
    """Everything that must not change across a resume, so that one metrics.json never mixes two
    rewards or two learners: the reward's identity (vlmrm_exp/rewards/identity.py) and RUN_NODES."""
    from omegaconf import OmegaConf

    from vlmrm_exp.rewards.identity import reward_identity

    run = {}
    for node in RUN_NODES:
        value = cfg.get(node)
        run[node] = OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
    return {**reward_identity(cfg), **run}


class CheckpointError(Exception):
    """A checkpoint file that cannot be read (corrupt, or of another format version); the run
    turns it into its exit status (errors.EXIT_CORRUPT_CHECKPOINT)."""


class Checkpoint:
    """A verified checkpoint file read into memory (meta) and opened for the rest."""

    def __init__(self, path: Path):
        self.path = path
        try:
            with zipfile.ZipFile(path) as zf:
                bad = zf.testzip()
                if bad is not None:
                    raise zipfile.BadZipFile(f"bad CRC in {bad}")
                self.meta = json.loads(zf.read("meta.json"))
                self.members = set(zf.namelist())
        except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError) as e:
            raise CheckpointError(
                f"checkpoint {path} is corrupt ({type(e).__name__}: {e}); move it away to "
                "start this run dir over, or use another hydra.run.dir"
            ) from None
        if self.meta.get("version") != FORMAT_VERSION:
            raise CheckpointError(
                f"checkpoint {path} has format version {self.meta.get('version')}, "
                f"this code reads version {FORMAT_VERSION}"
            )

    @property
    def num_timesteps(self) -> int:
        return int(self.meta["num_timesteps"])

    def complete(self, total_timesteps: int) -> bool:
        """Written after training reached ``total_timesteps``: nothing is left to train."""
        return bool(self.meta["final"]) and self.num_timesteps >= total_timesteps

    def check_compatible(self, cfg) -> None:
        """ConfigError naming the first key whose value differs from the checkpoint's run."""
        from vlmrm_exp.errors import ConfigError
        from vlmrm_exp.rewards.identity import first_difference, flatten

        saved_identity, now_identity = self.meta["identity"], resume_identity(cfg)
        key = first_difference(saved_identity, now_identity)
        if key is not None:
            saved, now = flatten(saved_identity).get(key), flatten(now_identity).get(key)
            raise ConfigError(
                f"{key}={_short(now)}: the run dir's checkpoint ({self.path}) was trained with "
                f"{key}={_short(saved)}; resume with the same value or use another hydra.run.dir"
            )

    def read(self, name: str) -> bytes:
        try:
            with zipfile.ZipFile(self.path) as zf:
                return zf.read(name)
        except (zipfile.BadZipFile, KeyError, OSError) as e:
            raise CheckpointError(f"checkpoint {self.path}: cannot read {name} ({e})") from None

    def load_vecnormalize(self, venv):
        """The saved VecNormalize (statistics) wrapped around ``venv``."""
        norm = pickle.loads(self.read("vecnormalize.pkl"))
        norm.set_venv(venv)
        return norm

    def load_model(self, algo_cls, env, device: str):
        """The SB3 model with its collection state (force_reset=False: the envs are not reset, their
        episodes go on) and its replay buffer, the unfinished episodes' transitions included."""
        model = algo_cls.load(io.BytesIO(self.read("model.zip")), env=env, device=device, force_reset=False)
        if "replay_buffer.pkl" in self.members:
            model.load_replay_buffer(io.BytesIO(self.read("replay_buffer.pkl")), truncate_last_traj=False)
        return model

    def restore(self, model, reward_env, callbacks: dict) -> None:
        """Restore what SB3's own files do not hold. Call after ``load_model`` (its setup reseeds)."""
        run_state.restore(model, reward_env, callbacks, pickle.loads(self.read("state.pkl")))


def _short(value, limit: int = 80) -> str:
    """A value for a one-line message: long prompts are cut."""
    text = " ".join(str(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def find(run_dir: Path) -> Checkpoint | None:
    """The run dir's checkpoint, verified; None when there is none. Corrupt -> CheckpointError."""
    path = Path(run_dir) / CHECKPOINT_NAME
    return Checkpoint(path) if path.exists() else None


def write(
    path: Path,
    model,
    snapshot: run_state.Snapshot,
    cfg,
    final: bool = False,
    train_time_s: float = 0.0,
) -> None:
    """Write ``snapshot`` and the model (networks now, collection state the snapshot's) atomically:
    temp file, verify, fsync, ``os.replace``."""
    meta = {
        "version": FORMAT_VERSION,
        "num_timesteps": snapshot.num_timesteps,
        "final": final,
        "target_timesteps": int(cfg.total_timesteps),
        "n_updates": compat.sb3_n_updates(model),
        "envs_saved": snapshot.envs_saved,
        "written": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "train_time_s": float(train_time_s),
        "identity": resume_identity(cfg),
        "replay_buffer_transitions": None,
    }
    model_bytes = io.BytesIO()
    with run_state.model_at(model, snapshot):
        model.save(model_bytes)
    tmp = path.with_name(path.name + ".tmp")
    try:
        _write_zip(tmp, model_bytes.getvalue(), model, snapshot, meta)
        Checkpoint(tmp)  # verify before it may replace a good one
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    with contextlib.suppress(OSError):  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        os.fsync(dir_fd)
        os.close(dir_fd)


def _write_zip(tmp: Path, model_zip: bytes, model, snapshot: run_state.Snapshot, meta: dict) -> None:
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    with open(tmp, "wb") as f:
        with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            zf.writestr("model.zip", model_zip)
            if isinstance(model, OffPolicyAlgorithm) and model.replay_buffer is not None:
                buf = model.replay_buffer
                queued = len(getattr(buf, "queue", ()))  # held back (scoring.fill=interpolate)
                meta["replay_buffer_transitions"] = int((buf.size() + queued) * buf.n_envs)
                with zf.open("replay_buffer.pkl", "w", force_zip64=True) as member:
                    pickle.dump(buf, member, protocol=pickle.HIGHEST_PROTOCOL)
            if snapshot.vecnormalize is not None:
                zf.writestr("vecnormalize.pkl", snapshot.vecnormalize)
            zf.writestr("state.pkl", pickle.dumps(snapshot.state, protocol=pickle.HIGHEST_PROTOCOL))
            zf.writestr("meta.json", json.dumps(meta, indent=2))
        f.flush()
        os.fsync(f.fileno())
