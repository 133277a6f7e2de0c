"""The envs themselves: one adapter per env (what differs between them) and the MuJoCo cameras.
The sub-env stacks the pipeline steps are built in ``vlmrm_exp.render``."""

from __future__ import annotations

import logging
import os

logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL logs a missing accelerator at INFO
# Headless MuJoCo rendering needs an OpenGL platform chosen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from vlmrm_exp.envs.adapters import ADAPTERS, adapter_for  # noqa: E402
from vlmrm_exp.envs.cameras import Camera, CameraSchedule, camera_schedule  # noqa: E402

__all__ = ["ADAPTERS", "Camera", "CameraSchedule", "adapter_for", "camera_schedule"]
