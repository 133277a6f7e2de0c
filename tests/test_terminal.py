"""What a run prints: the start line, the progress bars, warnings that mean something and the
result table; no line from a library we did not choose to show (SDL's "XDG_RUNTIME_DIR is
invalid", ALSA, a second "random weights" notice from open_clip, imageio-ffmpeg's resize)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]

OURS = [
    re.compile(
        r"\[\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3}\]\[vlmrm_exp\]\[(INFO|WARNING)\] \S.*"
    ),  # our log lines
    re.compile(r" *\d+% ━+ [\d,]+/[\d,]+ .*it/s \]"),  # the training progress bar (rich)
    re.compile(r"evaluate: +\d+%\|.*\]"),  # the evaluation progress bar (tqdm)
    re.compile(r"  [a-z_ ]+?  +\S.*"),  # the result table
    re.compile(r"  run dir: \S+"),
]


def _stray(text: str) -> list[str]:
    lines = [line.rstrip() for line in re.split(r"[\r\n]", text)]
    return [line for line in lines if line.strip() and not any(p.fullmatch(line) for p in OURS)]


@pytest.mark.slow  # subprocess, multirun or long: the slow tier (make test-slow)
def test_short_cartpole_run_prints_only_our_lines(tmp_path):
    # A headless session as on a cluster node: no display, no runtime dir, no SDL settings.
    drop = ("SDL_", "XDG_RUNTIME_DIR", "DISPLAY", "WAYLAND_DISPLAY")
    env = {k: v for k, v in os.environ.items() if not k.startswith(drop)}
    # clip_tiny: CartPole frames rendered (pygame) for the reward model and for a video.
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlmrm_exp",
            "env=cartpole",
            "rm=clip_tiny",
            "total_timesteps=40",
            "n_envs=2",
            "eval.n_episodes=2",
            "task.video.n_episodes=1",
            f"hydra.run.dir={tmp_path / 'run'}",
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert _stray(out.stderr) == [] and _stray(out.stdout) == []
    assert "training a2c on CartPole-v1 with rm=clip_tiny" in out.stdout and "run dir:" in out.stdout
    assert list((tmp_path / "run" / "videos").glob("*.mp4"))


def test_video_frames_are_padded_to_macro_blocks_not_rescaled():
    from vlmrm_exp.video import pad_to_blocks

    frames = np.random.default_rng(0).integers(0, 256, (2, 456, 536, 3), dtype=np.uint8)  # Taxi's size
    padded = pad_to_blocks(frames)
    assert padded.shape == (2, 464, 544, 3)
    assert np.array_equal(padded[:, :456, :536], frames)
    assert not padded[:, 456:].any() and not padded[:, :, 536:].any()
    square = frames[:, :224, :224]
    assert pad_to_blocks(square) is square
