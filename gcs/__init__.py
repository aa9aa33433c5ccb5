"""Ground-station position control for PX4 quadrotors over MAVLink (seed 003's architecture)."""

__version__ = "0.1.0"
