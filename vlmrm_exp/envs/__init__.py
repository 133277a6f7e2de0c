"""The envs themselves: one adapter per env (what differs between them) and the MuJoCo cameras.
The sub-env stacks the pipeline steps are built in ``vlmrm_exp.render``."""

from __future__ import annotations

import logging
import os

logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL logs a missing accelerator at INFO
# Headless MuJoCo rendering needs an OpenGL platform chosen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
# The pygame envs (CartPole, Pendulum, Taxi) draw frames into memory surfaces, but their
# pygame.init() makes SDL probe a display (Wayland: "error: XDG_RUNTIME_DIR is invalid or not set
# in the environment.") and a sound card (ALSA errors) first. SDL's dummy drivers skip both.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from vlmrm_exp.envs.adapters import ADAPTERS, adapter_for  # noqa: E402
from vlmrm_exp.envs.cameras import Camera, CameraSchedule, camera_schedule  # noqa: E402

__all__ = ["ADAPTERS", "Camera", "CameraSchedule", "adapter_for", "camera_schedule"]
