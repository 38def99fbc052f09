"""Shared infrastructure of collab_uav: configuration files and their loader, validated node parameters, QoS profiles, message conversions, diagnostics helpers and the DDS environment guard."""

__version__ = "0.1.0"
