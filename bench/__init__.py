"""The benchmarks of collab_uav: ``make bench`` runs ``python -m bench`` from the repository root.

A top-level folder, not installed with the runtime packages. Modules that start a Python child
process give it :func:`child_env`, so the child finds this folder wherever it is started from.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

#: The repository root (the folder that holds ``bench/``).
ROOT = Path(__file__).resolve().parents[1]


def child_env(base: Mapping[str, str] | None = None, **extra: str) -> dict[str, str]:
    """``base`` (default: this process's environment) with the repository root on PYTHONPATH."""
    env = dict(os.environ if base is None else base, **extra)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(ROOT), env.get('PYTHONPATH', '')) if p)
    return env
