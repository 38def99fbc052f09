"""LQR design that reproduces the paper gain tables, the front UAV LQR position autopilot and the rear UAV relative-position LQR controller."""

__version__ = "0.1.0"
