"""The simulated vehicle's onboard flight software (PX4-like).

Inner loops used by :class:`plant_sim.vehicle.SimVehicle` inside its numba kernel:
``attitude_control`` (quaternion attitude P → rate setpoint), ``rate_control`` (rate PID → normalized
torque), ``mixer`` (quad-X allocation with roll/pitch priority over yaw), ``attitude_eso`` (optional
torque-disturbance rejection, seed 003 Table V). Position control (``mc_pos_control``), the hover thrust
estimator and the commander live beside them and are owned by the MAVLink/commander rooms.
"""
