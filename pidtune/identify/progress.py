"""The progress line of long fits: :func:`pidtune.progress.terminal_progress`, under its old name.

The one progress module is :mod:`pidtune.progress`; this module keeps
``from pidtune.identify.progress import terminal_progress`` working for the identify
command (the CLI passes it as ``progress=`` to the fit; the library never prints).

Examples
--------
>>> import io
>>> hook = terminal_progress(io.StringIO())          # not a terminal: silent
>>> hook({"stage": "exact", "structure": "fopdt", "iteration": 3, "cost": 1.5, "elapsed": 9.0})
"""
from __future__ import annotations

from ..progress import terminal_progress

__all__ = ["terminal_progress"]
