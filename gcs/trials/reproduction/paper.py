"""The papers' published rows that docs/REPRODUCTION.md sets our numbers beside, and the fixed text.

Seed 003 Tables I-V (hover in fan wind; [x y z] cm, the "MSE (cm)" column is an RMS), seed 004
Table 2 (step with constant disturbances: ISE, ITAE, MIA deg, VTF, disturbance-estimate RMSEs),
seed 002 Table 1 (spiral: RMS error m); the verdict tolerances; the notes and the per-row reasons
written after looking at the runs.
"""

from __future__ import annotations

from dataclasses import dataclass


#: A row agrees when |our MaxAE_y / PI − the paper's| is at most this (issue 9's acceptance rule).
RATIO_TOLERANCE = 0.15

#: A baseline row that is a prediction (Table V's PI) agrees on magnitude within this relative error.
AGREE_TOLERANCE = 0.25


@dataclass(frozen=True)
class PaperRow:
    label: str                          # our run label in the trial
    paper_name: str
    table: str
    mae_cm: tuple[float, float, float]
    rms_cm: tuple[float, float, float]
    max_cm: tuple[float, float, float]


# seed 003, Tables I-IV ([x y z] cm; the "MSE (cm)" column is an RMS)
HOVER_ROWS = (
    PaperRow("pi", "PI", "I", (0.94, 3.58, 0.53), (1.13, 5.25, 0.72), (2.81, 15.63, 2.67)),
    PaperRow("adrc", "ADRC", "I", (0.88, 2.16, 0.85), (1.13, 3.68, 1.23), (3.31, 16.0, 6.38)),
    PaperRow("adrc", "ADRC (second run)", "III", (0.50, 1.518, 1.01), (0.65, 2.23, 1.27), (2.15, 7.45, 3.69)),
    PaperRow("mrac", "MRAC", "I", (0.45, 1.72, 1.02), (0.55, 2.69, 1.29), (1.86, 9.50, 4.01)),
    PaperRow("imrac", "I-MRAC", "II", (0.58, 1.44, 0.51), (0.77, 2.07, 0.67), (2.24, 8.01, 2.44)),
    PaperRow("pi_eso", "PI + ESO", "IV", (0.78, 1.65, 0.68), (0.97, 2.23, 0.90), (3.07, 8.66, 3.13)),
    PaperRow("pi_do", "PI + DO", "IV", (0.67, 1.53, 0.53), (0.89, 2.24, 0.68), (2.39, 9.85, 2.55)),
    PaperRow("pi_adaptive", "PI + Adaptive", "IV", (0.62, 1.14, 0.59), (0.79, 2.21, 0.80), (2.12, 9.57, 3.67)),
)

# seed 003, Table V (PI with tr95 = 2 s, with and without the attitude ESO)
TORQUE_ROWS = (
    PaperRow("pi_tr2", "PI_pos (tr95 = 2 s)", "V", (0.56, 2.31, 0.53), (0.75, 3.94, 0.74), (2.72, 14.05, 3.52)),
    PaperRow("pi_tr2+att_eso", "PI_pos + ESO_att", "V", (0.71, 1.95, 0.52), (0.94, 2.99, 0.69), (3.50, 7.78, 2.49)),
)

# seed 004, Table 2: ISE, ITAE, MIA (deg), VTF, RMSEEFD, RMSEETD
STEP_ROWS = (
    ("cascade PID", "px4_cascade", (2.3334, 2.4060, 19.5259, 3.3635, None, None)),
    ("ADRC", "adrc", (1.8498, 1.9539, 23.8298, 3.0931, 1.8140, 4.0141)),
    ("PPDSC", None, (1.6102, 1.2179, 22.3933, 2.9834, 1.5764, 3.2063)),
    ("PPAISC", None, (1.69476, 1.2330, 15.0335, 2.2569, 0.6319, 2.1411)),
)

# seed 002, Table 1: RMS error (m) [x y z]
SPIRAL_ROWS = (
    ("FT generalized NDOB + TSMC (proposed)", None, (0.1418, 0.1471, 0.0346)),
    ("adaptive backstepping", None, (0.1675, 0.4125, 0.2144)),
    ("PD", None, (0.4993, 0.8987, 0.9023)),
)

SEED002_TABLE1 = {"tsmc_gndob": (0.1418, 0.1471, 0.0346)}

SEED004_TABLE2 = {  # ISE, ITAE, MIA (deg), VTF, RMSEEFD, RMSEETD
    "seed004_pid": (2.3334, 2.4060, 19.5259, 3.3635, None, None),
    "seed004_adrc": (1.8498, 1.9539, 23.8298, 3.0931, 1.8140, 4.0141),
    "ppdsc": (1.6102, 1.2179, 22.3933, 2.9834, 1.5764, 3.2063),
    "ppaisc": (1.69476, 1.2330, 15.0335, 2.2569, 0.6319, 2.1411),
}

#: Fixed explanations appended to the document (how the numbers are made, known limits).
NOTES: dict[str, str] = {
    "How these numbers are made": (
        "Every run is a whole offboard flight: the ground station (`gcs.station.GroundStation`: MAVLink link,"
        " offboard session, the controller, the setpoint builder) streams setpoints, arms, switches to"
        " OFFBOARD, takes off to the hover point, holds it (or follows the step/spiral), then lands and"
        " disarms, against the bundled simulated PX4 vehicle (`plant_sim`: 1 kHz rigid body, rotors with"
        " ESC lag, battery, drag and rotor H-force on the air-relative velocity, centre-of-pressure torque,"
        " PX4-like attitude/rate control, 50 Hz mocap). Fast mode runs both in one process on simulated"
        " time with the same MAVLink bytes through an in-memory pipe that applies the 40 ms uplink delay;"
        " `gcs trial --realtime` runs the same trial against a `plant-sim serve` subprocess over UDP, and"
        " `tests/test_trial_realtime.py` checks the two modes agree on MaxAE_y within 10 %. Errors are the"
        " sim's true position minus the reference (not the noisy, delayed measurement the station flies on),"
        " sampled at the 50 Hz station ticks over the trial's metrics window. Per-run files (results.json,"
        " tables, plots, tlogs) are in the output folder printed by the command."),
    "Known limits": (
        "The paper's rig and ours share the published numbers (mass, inertia, ESC lag, 40 ms, 50 Hz, ~5 m/s"
        " along y, fans at 25/55 s); everything else is a documented choice in `configs/vehicles/mk_quad.toml`"
        " and `configs/trials/hover_wind.toml` (drag coefficients up to the one calibrated gain, centre of"
        " pressure, fan ramp, turbulence, mocap noise, PX4-like attitude gains). The torque-rejection rows"
        " (Table V) use the sim's onboard attitude ESO; no ground-station controller estimates torque, so"
        " RMSE τ̂ is only reported where that ESO runs. Injected disturbances (seeds 002/004) exist only in"
        " fast mode. Table I and Table III give two different ADRC runs; both are compared with the same"
        " `adrc` results."),
}

#: Likely reasons when a row differs from the paper (written after looking at the runs; see the
#: document for the numbers they refer to). Keys are run labels.
REASONS: dict[str, str] = {
    "pi_do": ("This DO is not the paper's as printed: it models its input path (uplink delay, ESC lag, the"
              " attitude loop; `input_model = \"delay_lag\"`), which is why it tracks the force so closely. The"
              " paper's DO as printed (the commanded force felt at once) does not hold the hover on this rig: it"
              " limit-cycles at about 1 Hz with tens of cm even in still air (see the input-model table below), so the paper's rig evidently had less lag in its thrust path than this"
              " one, or its DO ran at a lower bandwidth than the printed L = 2π·1.1 Hz rule gives."),
    "pi_tr2": ("On this rig the tr95 = 2 s PI is stable (still-air RMS well under 1 cm) and stiffer than the"
               " tr95 = 3 s PI, so it holds the fan steps much better; the paper's Table V PI peak (14.05 cm) is"
               " nearly its Table I PI's (15.63 cm at tr95 = 3 s), which this rig does not reproduce: with the"
               " calibrated drag, a 1.5× faster position loop cuts the peak by about 2.4× here."),
    "pi_tr2+att_eso": ("The attitude ESO has almost nothing left to reject: mk_quad's attitude and rate gains are"
                       " autotuned (plant_sim.autopilot.autotune), and the stiffer rate loop itself holds the wind"
                       " torque — a constant 0.1 N·m roll torque step tilts the vehicle by 0.42° peak with these"
                       " gains (0.39° with the ESO) against 2.46° (1.82°) with PX4's default gains"
                       " (tests/test_sim_autopilot.py). The paper's rig ran PX4's attitude loop, whose defaults leave"
                       " the torque to the ESO; on the PX4-default rig here the tr95 = 2 s PI limit-cycles, so the"
                       " pair cannot be flown there either."),
}
