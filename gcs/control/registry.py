"""Controllers by name: ``make_controller(name, mass_kg, config=None, overrides=None, dt=0.02)``.

Each name has a preset ``configs/controllers/<name>.toml`` that names the *rule parameters* of
seed 003 section V (tr95_s, xi, observer_hz, gamma, nu, ...); the gains are computed from them in
gcs.control.gains. ``config`` may be another TOML file with the same layout; ``overrides`` changes
keys before reading, as a nested dict (``{"feedback": {"tr95_s": 2.0}}``) or dotted keys
(``{"feedback.tr95_s": 2.0}``). Every problem is a plant_sim.configfile.ConfigError naming the
file, the key and the reason (the CLIs turn it into exit code 2).

Config layout::

    description = "..."
    [feedback]   law = "pi" | "pd" | "adrc" | "px4" | "onboard", + the law's rule parameters
    [estimator]  kind = "none" | "do" | "eso" | "adaptive" | "ndo" | "ftsdo", + its parameters, and for
                 the observers input_model = "delay_lag" (default) | "paper"
    [limits]     max_tilt_deg, min_thrust_g, max_thrust_g, thrust_xy_margin   (force-space output guards)

The observers' input model (``input_model = "delay_lag"``) holds no hand-set constant: the actuator
response comes from ``vehicle_params`` (the vehicle file: ESC τ, attitude/rate gains, inertia; see
gcs.control.actuation) and the delay from ``uplink_delay`` (the trial's link, or the link's
measured TIMESYNC round trip in ``gcs fly``, see gcs.station). ``NAME_paper`` (PAPER_VARIANTS) is NAME with
``input_model = "paper"``: seed 003's observers as written (the commanded force felt at once).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path
from typing import Any

from gcs.control.base import GRAVITY, PositionController
from gcs.control.composite import ComposedController
from gcs.control.estimators import AdaptiveEstimator, DisturbanceObserver, ExtendedStateObserver, InputModel, NoEstimator
from gcs.control.estimators.base import INPUT_MODELS, UplinkDelay
from gcs.control.estimators.adaptive import REGRESSOR_TERMS
from gcs.control.feedback import AdrcFeedback, IMracFeedback, MracFeedback, PiFeedback
from gcs.control.gains import adrc_gains, pd_gains, pi_gains, td_omega
from gcs.control.px4 import Px4CascadeController, Px4OnboardController
from gcs.control.setpoint import ForceLimits
from plant_sim.autopilot.mc_pos_control import PositionControlParams
from plant_sim.configfile import CONFIG_DIR, ConfigError, Section, resolve_config

CONTROLLER_NAMES: tuple[str, ...] = (
    "pi", "pi_do", "pi_eso", "adrc", "mrac", "imrac", "pi_adaptive", "px4_cascade", "px4_onboard",
    "pi_tr2", "pi_ndo", "pi_ftsdo",
)
"""Every name ``make_controller`` accepts (DESIGN.md section 4 plus the extra variants)."""

PAPER_VARIANTS: tuple[str, ...] = ("pi_do_paper", "pi_eso_paper", "adrc_paper", "pi_ndo_paper", "pi_ftsdo_paper")
"""Also accepted by ``make_controller``: the observer controllers with ``input_model = "paper"``
(seed 003's observers as written). Not in CONTROLLER_NAMES: on this rig (40 ms uplink, 0.1 s ESCs)
they oscillate or crash, so they are not offered for flying; trials reach them by name or with
``[controller.NAME.estimator] input_model = "paper"``."""

DEFAULT_VEHICLE = "mk_quad"   # the actuation model's vehicle when the caller gives none

FEEDBACK_LAWS = ("pi", "pd", "adrc", "px4", "onboard")
ESTIMATOR_KINDS = ("none", "do", "eso", "adaptive", "ndo", "ftsdo")


def controller_config_path(name: str) -> Path:
    return CONFIG_DIR / "controllers" / f"{name}.toml"


def make_controller(name: str, mass_kg: float, config: str | Path | None = None,
                    overrides: dict[str, Any] | None = None, dt: float = 0.02, *,
                    hover_thrust_fn=None, vehicle_params=None, uplink_delay=None,
                    clock=None) -> PositionController:
    """Build a controller. ``name`` must be in CONTROLLER_NAMES unless ``config`` is given (a TOML
    file, or the name of a preset in configs/controllers used under the label ``name``).

    ``mass_kg`` is the mass the controller assumes (Assumption 2); ``dt`` the nominal control
    period (s); ``hover_thrust_fn(voltage) -> normalized hover thrust`` is used by px4_cascade.
    The observers' delay_lag input model uses ``vehicle_params`` (plant_sim.params.VehicleParams;
    None: the DEFAULT_VEHICLE preset), ``uplink_delay`` (s: a number, or a callable returning the
    current estimate or None; None: 0) and ``clock`` (the station clock stamping each command's
    send time; None: the measurement's time).
    """
    if config is None and name in PAPER_VARIANTS:
        overrides = _merge_override(overrides, {"estimator": {"input_model": "paper"}})
        config = name[: -len("_paper")]
    if config is None:
        if name not in CONTROLLER_NAMES:
            raise ConfigError(name, None, f"unknown controller (known: {', '.join(CONTROLLER_NAMES)})")
        path = controller_config_path(name)
    else:
        path = resolve_config(config, "controllers")  # a file, or a preset name under configs/controllers
    if not (isinstance(mass_kg, (int, float)) and math.isfinite(mass_kg) and mass_kg > 0):
        raise ConfigError(path, "mass_kg", f"must be > 0 (got {mass_kg!r})")
    if not (dt > 0 and math.isfinite(dt)):
        raise ConfigError(path, "dt", f"must be > 0 (got {dt!r})")
    root = _load(path, overrides)
    return _build(name, float(mass_kg), root, dt, hover_thrust_fn,
                  _Actuation(vehicle_params, uplink_delay, clock))


class _Actuation:
    """What the delay_lag input model needs, resolved only when a controller uses it."""

    def __init__(self, vehicle_params, uplink_delay, clock) -> None:
        self.vehicle_params = vehicle_params
        self.uplink_delay = uplink_delay
        self.clock = clock

    def input_model(self, kind: str, cls=InputModel) -> InputModel:
        if kind == "paper":
            return cls("paper")
        from gcs.control.actuation import ActuationDynamics

        delay = self.uplink_delay if self.uplink_delay is not None else 0.0
        return cls("delay_lag", ActuationDynamics(self.resolved_params()), UplinkDelay(delay))

    def resolved_params(self):
        from plant_sim.params import load_vehicle

        return self.vehicle_params if self.vehicle_params is not None else load_vehicle(DEFAULT_VEHICLE)

    def nominal_delay(self) -> float:
        """The uplink delay now (s): the number, or the source's current value (None → 0)."""
        return UplinkDelay(self.uplink_delay if self.uplink_delay is not None else 0.0).reset()


def _merge_override(overrides: dict[str, Any] | None, extra: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(overrides) if overrides else {}
    for k, v in _flatten(extra).items():
        out[k] = v
    return out


def _load(path: Path, overrides: dict[str, Any] | None) -> Section:
    import tomllib

    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(path, None, "no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, None, f"not valid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(path, None, f"cannot read: {exc}") from None
    if overrides:
        if not isinstance(overrides, dict):
            raise ConfigError(path, None, f"overrides must be a table of keys to values (got {type(overrides).__name__})")
        data = copy.deepcopy(data)
        for key, value in _flatten(overrides).items():
            parts = key.split(".")
            table = data
            for part in parts[:-1]:
                nxt = table.setdefault(part, {})
                if not isinstance(nxt, dict):
                    raise ConfigError(path, key, "override goes through a key that is not a table")
                table = nxt
            table[parts[-1]] = value
    return Section(data, path, "")


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(_flatten(v, key))
        else:
            out[key] = v
    return out


def _limits(root: Section, mass_kg: float) -> ForceLimits:
    lim = root.section("limits", required=False)
    tilt = lim.number("max_tilt_deg", 45.0, min=1.0, max=89.0)
    tmin = lim.number("min_thrust_g", 0.1, min=0.0, max=1.0)
    tmax = lim.number("max_thrust_g", 1.8, min=1.0, max=10.0)
    margin = lim.number("thrust_xy_margin", 0.3, min=0.0, max=0.9)  # fraction of max thrust (PX4 MPC_THR_XY_MARG)
    lim.done()
    w = mass_kg * GRAVITY
    return ForceLimits(math.radians(tilt), tmin * w, tmax * w, margin * tmax * w)


_REMOVED_KEYS = ("input_delay_s", "input_lag_s", "input_lag_xy_s", "input_delay_xy_s")


def _input_model(est: Section, kind: str, act: _Actuation) -> InputModel:
    for key in _REMOVED_KEYS:
        if est.has(key):
            raise est.error(key, "no longer a setting: the uplink delay comes from the link and the actuator "
                                 "response from the vehicle file (input_model = \"delay_lag\" | \"paper\")")
    if kind in ("none", "adaptive"):
        if est.has("input_model"):
            raise est.error("input_model", f"only the observers use an input model (kind = {kind!r})")
        return InputModel("paper")
    return act.input_model(est.string("input_model", "delay_lag", choices=INPUT_MODELS))


def _build(name: str, m: float, root: Section, dt: float, hover_thrust_fn, act: _Actuation) -> PositionController:
    beyond = _build_beyond(name, m, root, dt, act)   # BEYOND THE PAPER block (end of this file)
    if beyond is not None:
        return beyond
    description = root.string("description", "")
    fb = root.section("feedback")
    law = fb.string("law", choices=FEEDBACK_LAWS)

    if law in ("px4", "onboard"):
        params = _px4_params(fb)
        fb.done()
        est = root.section("estimator", required=False)
        if est.has("kind") and est.string("kind") != "none":
            raise est.error("kind", f"the {law!r} law has its own integrator; only kind = \"none\" is allowed")
        est.done()
        root.section("limits", required=False).done()  # PX4's own limits are feedback parameters
        root.done()
        if law == "px4":
            return Px4CascadeController(name, m, params, hover_thrust_fn)
        return Px4OnboardController(name, m, params)

    est = root.section("estimator", required=False)
    kind = est.string("kind", "none", choices=ESTIMATOR_KINDS)
    observer_hz = None
    if kind in ("do", "eso", "ndo"):
        observer_hz = est.positive("observer_hz", 1.1)
        if observer_hz > 0.5 / dt:
            raise est.error("observer_hz", f"must be below the Nyquist frequency {0.5 / dt:g} Hz (got {observer_hz:g})")

    if law == "pi":
        gains = pi_gains(m, fb.positive("tr95_s", 3.0), _xi(fb, "xi", 0.9, strict=True),
                         fb.number("setpoint_weight", 1.0, min=0.0, max=1.0))
        ilim = fb.number("integrator_limit_g", 0.5, min=0.0, max=5.0) * m * GRAVITY
        feedback = IMracFeedback(m, gains, ilim) if kind == "adaptive" else PiFeedback(m, gains, ilim)
    elif law == "pd":
        gains = pd_gains(m, fb.positive("tr95_s", 3.0), _xi(fb, "xi", 0.9, strict=False))
        feedback = MracFeedback(m, gains)
    else:  # adrc
        if kind != "eso":
            raise est.error("kind", "ADRC needs kind = \"eso\" (its observer frequency sets the tracking gains)")
        ag = adrc_gains(observer_hz, _xi(fb, "xi_t", 0.9, strict=False),
                        fb.number("tracking_ratio", 0.5, min=0.05, max=2.0, min_exclusive=True))
        feedback = AdrcFeedback(m, ag, td_omega(fb.positive("td_tr95_s", 3.0), _xi(fb, "td_xi", 1.0, strict=False)),
                                _xi(fb, "td_xi", 1.0, strict=False))
    fb.done()

    if kind == "none":
        estimator = NoEstimator(m)
    elif kind == "do":
        estimator = DisturbanceObserver(m, observer_hz)
    elif kind == "eso":
        estimator = ExtendedStateObserver(m, observer_hz)
    elif kind == "adaptive":
        estimator = _adaptive(est, m)
    elif kind == "ndo":
        from gcs.control.estimators.ndo import FiniteTimeNdo
        estimator = FiniteTimeNdo(m, observer_hz, est.number("exponent", 0.8, min=0.5, max=1.0),
                                  est.positive("error_scale_mps", 0.05))
    else:  # ftsdo
        from gcs.control.estimators.ftsdo import FiniteTimeStableDo
        r = est.number("r", 9.0 / 7.0, min=1.0, max=2.0, min_exclusive=True)
        if r >= 2.0:
            raise est.error("r", f"must be < 2 (got {r:g})")
        estimator = FiniteTimeStableDo(m, est.positive("lambda", 1.0), r,
                                       est.number("prefilter_hz", 2.0, min=0.0, max=0.5 / dt))
    input_model = _input_model(est, kind, act)
    est.done()
    limits = _limits(root, m)
    root.done()
    return ComposedController(name, m, feedback, estimator, limits, input_model, description, clock=act.clock)


def _xi(sec: Section, key: str, default: float, strict: bool) -> float:
    xi = sec.number(key, default, min=0.0, max=1.0, min_exclusive=True)
    if strict and xi >= 1.0:
        raise sec.error(key, f"must be < 1 (the rule places a complex pole pair; got {xi:g})")
    return xi


def _adaptive(est: Section, m: float) -> AdaptiveEstimator:
    regressor = est.raw("regressor", list(REGRESSOR_TERMS))
    if (not isinstance(regressor, list) or not regressor
            or not all(isinstance(t, str) and t in REGRESSOR_TERMS for t in regressor)):
        raise est.error("regressor", f"must be a non-empty list of {', '.join(REGRESSOR_TERMS)} (got {regressor!r})")
    tm = est.section("theta_max", required=False)
    theta_max = {}
    for term in REGRESSOR_TERMS:
        if tm.has(term):
            theta_max[term] = tm.positive(term)
    tm.done()
    return AdaptiveEstimator(m, gamma=est.positive("gamma", 50.0), nu=est.number("nu", 0.1, min=0.0, max=10.0),
                             q_scale=est.positive("q_scale", 1.0), regressor=tuple(regressor), theta_max=theta_max,
                             projection_epsilon=est.number("projection_epsilon", 0.1, min=0.001, max=1.0))


_PX4_KEYS = ("xy_p", "z_p", "xy_vel_p", "xy_vel_i", "xy_vel_d", "z_vel_p", "z_vel_i", "z_vel_d", "vel_max_xy",
             "vel_max_up", "vel_max_down", "tilt_max_deg", "thrust_min", "thrust_max", "thrust_xy_margin",
             "hover_thrust", "vel_deriv_lpf_hz")


def _px4_params(fb: Section) -> PositionControlParams:
    defaults = PositionControlParams()
    values = {k: fb.number(k, getattr(defaults, k), min=0.0) for k in _PX4_KEYS}
    values["decouple_acc"] = fb.boolean("decouple_acc", defaults.decouple_acc)
    try:
        return PositionControlParams(**values)
    except ValueError as exc:
        raise fb.error(None, str(exc)) from None


# =============================================================================================
# BEYOND THE PAPER (issue 10) — one block, to port as a plug-in: names, config kinds, builder.
# Prediction over the known delays (gcs.control.predictor), L1 adaptive (estimators/l1.py),
# INDI (estimators/indi.py), and the designed combination (gcs.control.delay_design).
# A config is one of these when its [estimator] kind is "l1"/"indi" or it has a [prediction] table.
# =============================================================================================
BEYOND_NAMES: tuple[str, ...] = ("pi_pred_do", "l1_ac", "indi", "best_pred")
BEYOND_ESTIMATORS = ("l1", "indi")
CONTROLLER_NAMES = CONTROLLER_NAMES + BEYOND_NAMES


def _build_beyond(name: str, m: float, root: Section, dt: float, act: _Actuation) -> PositionController | None:
    est = root.section("estimator", required=False)
    kind = est.string("kind", "none") if est.has("kind") else "none"
    if kind not in BEYOND_ESTIMATORS and not root.has("prediction"):
        return None
    from gcs.control.predictor import PredictedFeedback, PredictingInputModel, StatePredictor

    description = root.string("description", "")
    fb = root.section("feedback")
    law = fb.string("law", choices=("pi", "pd"))
    xi = _xi(fb, "xi", 0.9, strict=(law == "pi"))
    pred = root.section("prediction", required=False)
    predict = pred.boolean("enabled", True) if root.has("prediction") else False
    design = None
    if pred.has("phase_margin_deg"):
        # the gains from the stated rule on the linear delay + actuation model (gcs.control.delay_design)
        from gcs.control.delay_design import design_pred_do
        design = design_pred_do(act.resolved_params(), m, act.nominal_delay(),
                                phase_margin_deg=pred.number("phase_margin_deg", 45.0, min=10.0, max=80.0),
                                mismatch_margin_deg=pred.number("mismatch_margin_deg", 30.0, min=5.0, max=80.0),
                                delay_range_s=tuple(pred.vector("delay_range_s", 2, check=lambda v: v >= 0.0)),
                                xi=xi, dt=dt)
    actuator_feedback = pred.boolean("actuator_feedback", False) if predict else False
    pred.done()
    tr95 = design.tr95_s if design is not None else fb.positive("tr95_s", 3.0)
    kf = 0.0
    if law == "pi":
        gains = pi_gains(m, tr95, xi, fb.number("setpoint_weight", 1.0, min=0.0, max=1.0))
        if actuator_feedback:
            # poles placed on the plant with the actuator's lag τ_a (from the vehicle file's model)
            from gcs.control.delay_design import actuator_time_constant, lag_pi_gains
            lg = lag_pi_gains(m, tr95, xi, actuator_time_constant(act.resolved_params()))
            gains = dataclasses.replace(gains, kp=lg.kp, kv=lg.kv, ki=lg.ki, lam=lg.kp)
            kf = lg.kf
        feedback = PiFeedback(m, gains, fb.number("integrator_limit_g", 0.5, min=0.0, max=5.0) * m * GRAVITY)
    else:
        feedback = PiFeedback(m, pd_gains(m, tr95, xi))   # P-D (no integrator): INDI's outer loop
    fb.done()
    if kind == "do":
        f_obs = design.observer_hz if design is not None else est.positive("observer_hz", 1.1)
        estimator = DisturbanceObserver(m, f_obs)
    elif kind == "l1":
        from gcs.control.estimators.l1 import L1AdaptiveEstimator
        estimator = L1AdaptiveEstimator(m, est.positive("filter_hz"), est.positive("predictor_hz"))
    elif kind == "indi":
        from gcs.control.estimators.indi import IncrementalForceEstimator
        estimator = IncrementalForceEstimator(m, est.positive("filter_hz"))
    elif kind == "none":
        estimator = NoEstimator(m)
    else:
        raise est.error("kind", f"with [prediction] the estimator must be none, do, l1 or indi (got {kind!r})")
    model = est.string("input_model", "delay_lag", choices=INPUT_MODELS)
    est.done()
    if predict and model != "delay_lag":
        raise root.error("prediction", "prediction needs the estimator's input_model = \"delay_lag\"")
    input_model = act.input_model(model, PredictingInputModel if predict else InputModel)
    limits = _limits(root, m)
    root.done()
    if predict:
        predictor = StatePredictor(m, input_model, act.clock)
        predictor.estimator = estimator
        feedback = PredictedFeedback(feedback, predictor, kf)
    ctrl = ComposedController(name, m, feedback, estimator, limits, input_model, description, clock=act.clock)
    if design is not None:
        ctrl.design = design
    return ctrl
# ================================ end BEYOND THE PAPER ======================================
