"""Emulated AR.Drone 2.0 quadrotors on loopback addresses, backed by the simulator.

The drone side of the AT, navdata and PaVE protocol (``emulator``), the rig that flies one
emulated drone against a real ``ardrone_bridge`` in tests and benchmarks (``rig``), and the
``ardrone_emulator`` node (``emulator_node``)."""

__version__ = "0.1.0"
