"""Multibody simulator of AR.Drone 2.0 quadrotors carrying a rigid load: a leaf package.

It imports only ``collab_uav_common``: never the controllers, the estimators, the bridge, the
emulator or the application (tests/unit/test_architecture.py holds that)."""

__version__ = "0.1.0"
