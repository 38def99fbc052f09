"""Multibody simulator of two AR.Drone 2.0 quadrotors carrying a rigid load, its sensors and camera, the AR.Drone protocol emulator and the collab-uav command-line tool."""

__version__ = "0.1.0"
