"""The process-graph builder: the processes (``bringup.ProcessSpec``) of a mission, a flight or an
emulation. Library code: it never imports a command module."""
