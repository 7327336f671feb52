"""SIGTERM as Ctrl-C: a terminated command saves what it ran and shuts down what it started,
through the same ``KeyboardInterrupt`` path a Ctrl-C takes."""

from __future__ import annotations

import signal
import threading
from typing import Any

__all__ = ["interrupt_on_sigterm"]


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def interrupt_on_sigterm() -> Any:
    """Make SIGTERM raise ``KeyboardInterrupt``; return the previous handler (``None`` off the
    main thread, where Python cannot set one) for the caller to restore."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_interrupt)
