"""The emulator's error type (pure: imports nothing)."""
from __future__ import annotations

__all__ = ['EmulatorError']


class EmulatorError(ValueError):
    """Invalid emulator setting (fault probabilities, rates, names)."""
