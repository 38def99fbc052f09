"""Parrot AR.Drone 2.0 bridge: AT command, navdata and PaVE video codecs, UDP/TCP link with watchdogs, and a ROS 2 node per drone."""

__version__ = "0.1.0"
