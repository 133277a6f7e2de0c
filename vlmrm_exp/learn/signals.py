"""Pre-emption signals: SIGTERM, SIGUSR1 and submitit's preemption signal (SIGUSR2 unless
``SUBMITIT_PREEMPT_SIGNAL`` says otherwise) become a flag the checkpointer checks between steps
(vlmrm_exp/learn/checkpointer.py); once the checkpoint is written, ``Preempted`` stops ``learn``
and the run exits 128 + the signal number (vlmrm_exp/errors.py), after handing the signal to
the handler installed before ours (submitit requeues the job there).
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from pathlib import Path
from typing import Self

from vlmrm_exp.errors import SIGNAL_CATCHERS

log = logging.getLogger("vlmrm_exp")


class Preempted(Exception):
    """Raised inside ``learn`` after the checkpoint for a received signal was written."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def preemption_signals() -> list[int]:
    """SIGTERM, SIGUSR1 and submitit's preemption signal (SIGUSR2 by default)."""
    sigs = [signal.SIGTERM, signal.SIGUSR1]
    name = "SIG" + os.environ.get("SUBMITIT_PREEMPT_SIGNAL", "USR2")
    extra = getattr(signal, name, None)
    if extra is not None and extra not in sigs:
        sigs.append(extra)
    return sigs


class SignalCatcher:
    """Turns preemption signals into a flag checked between steps; restores the old handlers on exit.

    The previous handler (submitit's requeue handler, say) is kept so it can be called once the
    checkpoint is on disk: ``forward()``.
    """

    def __init__(self):
        self.received: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> Self:
        if threading.current_thread() is not threading.main_thread():
            return self  # only the main thread may set handlers; the run then stops only by being killed
        SIGNAL_CATCHERS.append(self)
        for sig in preemption_signals():
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.received is None:
            self.received = signum
            log.warning("received %s: checkpointing at the next consistent step", signal.Signals(signum).name)

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        if self in SIGNAL_CATCHERS:
            SIGNAL_CATCHERS.remove(self)

    def forward(self) -> None:
        """Call the handler that was installed before ours (submitit requeues and exits there)."""
        handler = self._previous.get(self.received)
        if callable(handler):
            handler(self.received, None)


def stop_message(signum: int, steps: int, target: int, run_dir: Path) -> str:
    return (
        f"interrupted by {signal.Signals(signum).name} at step {steps}/{target}: checkpoint saved; "
        f"resume with: python -m vlmrm_exp <same overrides> hydra.run.dir={run_dir}"
    )
