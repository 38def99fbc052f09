"""Emulated AR.Drone 2.0 quadrotors on loopback addresses, backed by the simulator.

By layer: seeded packet faults (``faults``), the drone side of the AT, navdata and PaVE protocol
as a state machine on explicit time (``drone``; both pure: no sockets, no threads), the drones'
loopback sockets (``wire``), the loop that flies the simulation with them (``runner``), the
``ardrone_emulator`` node (``emulator_node``), and the rig that flies one emulated drone against a
real ``ardrone_bridge`` in tests and benchmarks (``rig``); ``errors`` holds their error type."""

__version__ = "0.1.0"
