"""A simulated PX4 quadrotor that speaks MAVLink like PX4 SITL (the paper's rig, seed 003)."""

__version__ = "0.1.0"
