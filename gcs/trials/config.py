"""Trial files: one TOML file describes a whole scripted experiment.

Read through :class:`plant_sim.configfile.Section`, so a bad file raises
``ConfigError(file, key, reason)`` and the CLI exits with code 2. Layout (all keys shown in
``configs/trials/hover_wind.toml``, the canonical one)::

    name = "hover_wind"            # trial name written to results.json
    description = "..."
    duration_s = 80.0              # simulated seconds per run
    seed = 1                       # base seed (turbulence, mocap noise, link); campaign seeds add 0..N-1
    controllers = ["pi", "pi_do"]  # default controller list (registry names)

    [vehicle]   name = "mk_quad"; attitude_eso = false        # preset name or a .toml path
    [wind]      ...                                           # passed as-is to plant_sim.wind.load_wind
    [link]      uplink_delay_ms = 40; downlink_delay_ms = 0; jitter_ms = 0; loss = 0.0
    [mocap]     position_noise_m = 0.0005; ...                # passed to the vehicle (sim-defined keys)
    [disturbance]                                             # optional injected force/torque (seeds 002, 004)
    [reference] kind = "hover" | "step" | "spiral"; position_ned = [0, 0, -1]; ...
    [metrics]   window_s = [20, 80]; flyaway_m = 3; crash_tilt_deg = 70; airborne_after_s = 10
    [calibration] drag_gain = 1.0                             # THE calibrated constant (see the file)
    [controller.pi] tr95_s = 3.0                              # per-controller overrides (make_controller)
    [[run]] label = "pi+att_eso"; controller = "pi"; attitude_eso = true   # explicit variants (optional)

[vehicle] and [[run]] take ``attitude_controller = "px4" | "tsmc_gndob" | "dsc"``: the onboard attitude law
(plant_sim.autopilot.custom_attitude) over the vehicle file's ``[autopilot] attitude_controller``, e.g.
``[[run]] label = "tsmc_gndob+onboard"; controller = "tsmc_gndob"; attitude_controller = "tsmc_gndob"``
(the real-time runner passes it as ``plant-sim serve --attitude-controller``).

Units: SI in the file except where the key name says otherwise (``_ms``, ``_deg``).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plant_sim.configfile import ConfigError, Section, load_toml, resolve_config

REFERENCE_KINDS = ("hover", "step", "spiral")


@dataclass(frozen=True)
class LinkConfig:
    """Link impairment, SI: seconds and a probability."""

    uplink_delay_s: float = 0.040       # ground station -> vehicle (seed 003: ~40 ms Wi-Fi)
    downlink_delay_s: float = 0.0       # vehicle -> ground station
    jitter_s: float = 0.0               # extra uniform [0, jitter] per datagram, both directions
    loss: float = 0.0                   # per-datagram drop probability, both directions


@dataclass(frozen=True)
class ReferenceConfig:
    """What the controller tracks once the vehicle has taken off (world NED, m).

    hover:  hold ``position_ned``.
    step:   hold ``position_ned`` until ``step_time_s``, then the reference jumps to ``step_to_ned``.
    spiral: hold ``position_ned`` (= the spiral's start point) until ``start_time_s``, then follow
            seed 002's spiral ``[r sin(w tau), r cos(w tau), z0 - climb tau]`` (tau = t - start),
            with its velocity and acceleration as feed-forward.
    """

    kind: str = "hover"
    position_ned: tuple[float, float, float] = (0.0, 0.0, -1.0)
    yaw_rad: float = 0.0
    step_time_s: float = 0.0
    step_to_ned: tuple[float, float, float] = (0.0, 0.0, -1.0)
    start_time_s: float = 0.0
    radius_m: float = 15.0
    omega_rad_s: float = 0.2
    climb_m_s: float = 0.5

    def at(self, t: float) -> tuple[tuple[float, float, float], tuple[float, float, float],
                                    tuple[float, float, float]]:
        """(position, velocity, acceleration) of the reference at time ``t`` (s), NED SI."""
        zero = (0.0, 0.0, 0.0)
        if self.kind == "step":
            return (self.step_to_ned if t >= self.step_time_s else self.position_ned), zero, zero
        if self.kind == "spiral" and t >= self.start_time_s:
            tau = t - self.start_time_s
            r, w = self.radius_m, self.omega_rad_s
            s, c = math.sin(w * tau), math.cos(w * tau)
            # seed 002 case 1: xi_d = [15 sin(2t/10), 15 cos(2t/10), -0.5 t - 5] (NED z: climbing)
            z0 = self.position_ned[2]
            return ((r * s, r * c, z0 - self.climb_m_s * tau),
                    (r * w * c, -r * w * s, -self.climb_m_s),
                    (-r * w * w * s, -r * w * w * c, 0.0))
        return self.position_ned, zero, zero

    @property
    def start_ned(self) -> tuple[float, float, float]:
        """Where the vehicle takes off to (the first point held)."""
        if self.kind == "spiral":
            return (0.0, self.radius_m, self.position_ned[2])
        return self.position_ned


@dataclass(frozen=True)
class MetricsConfig:
    window_s: tuple[float, float] = (20.0, 80.0)   # scored window, simulated s
    quiet_window_s: tuple[float, float] | None = None  # disturbance-free hover, for limit-cycle diagnostics
    flyaway_m: float = 3.0
    crash_tilt_deg: float = 70.0
    airborne_after_s: float = 10.0


@dataclass(frozen=True)
class DisturbanceConfig:
    """Extra force (world NED, N) and torque (body FRD, N m) injected in the sim, seed 002/004 style.

    Each component is ``constant + sum_k amp_k sin(2 pi f_k tau + phase_k)`` with ``tau = t - start_s``
    (the disturbance's own clock starts when it is switched on); zero before ``start_s``.
    """

    force_ned_N: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_frd_Nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force_sines: tuple[tuple[int, float, float, float], ...] = ()   # (axis, amp_N, freq_hz, phase_rad)
    torque_sines: tuple[tuple[int, float, float, float], ...] = ()  # (axis, amp_Nm, freq_hz, phase_rad)
    start_s: float = 0.0

    @property
    def active(self) -> bool:
        return any(self.force_ned_N) or any(self.torque_frd_Nm) or bool(self.force_sines or self.torque_sines)

    def at(self, t: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(force NED N, torque FRD N m) at time ``t`` (s)."""
        if t < self.start_s:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        tau = t - self.start_s
        f = list(self.force_ned_N)
        m = list(self.torque_frd_Nm)
        for axis, amp, freq, phase in self.force_sines:
            f[axis] += amp * math.sin(2.0 * math.pi * freq * tau + phase)
        for axis, amp, freq, phase in self.torque_sines:
            m[axis] += amp * math.sin(2.0 * math.pi * freq * tau + phase)
        return (f[0], f[1], f[2]), (m[0], m[1], m[2])


@dataclass(frozen=True)
class ControllerEntry:
    """One column of the comparison: a registry controller with its overrides and sim variant."""

    label: str                          # what tables and plots call it
    name: str                           # gcs.control.registry name
    overrides: dict[str, Any] = field(default_factory=dict)
    attitude_eso: bool | None = None    # None: the trial's [vehicle].attitude_eso
    source: str = "controllers"         # where it was declared: "controllers", "run[i]" or "--controllers"
    attitude_controller: str | None = None   # onboard attitude law; None: the trial's [vehicle].attitude_controller


@dataclass(frozen=True)
class TrialConfig:
    name: str
    file: Path
    description: str
    duration_s: float
    seed: int
    vehicle: str                        # preset name or resolved path
    attitude_eso: bool
    wind: dict[str, Any]                # the raw [wind] table (built per run with its seed)
    link: LinkConfig
    mocap: dict[str, Any]
    disturbance: DisturbanceConfig
    reference: ReferenceConfig
    metrics: MetricsConfig
    drag_gain: float                    # the one calibrated constant (seed 003 Table I, PI MaxAE_y)
    entries: tuple[ControllerEntry, ...]
    takeoff_s: float                    # when the vehicle must be holding the start point
    land_at_end: bool = True            # after duration_s: land and disarm like a real flight (not scored)
    controller_overrides: dict[str, dict[str, Any]] = field(default_factory=dict)  # [controller.<name>]
    attitude_controller: str | None = None   # [vehicle] attitude_controller: the onboard attitude law (None: the file's)

    # --- helpers ---------------------------------------------------------------------------------

    def wind_section(self) -> Section:
        """A fresh Section over the [wind] table, for ``plant_sim.wind.load_wind``."""
        return Section(copy.deepcopy(self.wind), self.file, "wind")

    def select(self, names: list[str]) -> "TrialConfig":
        """Only the entries whose label or controller name is in ``names`` (in that order).

        A name that is not an entry of the file is added as a plain entry (any registry name works);
        unknown registry names are caught when the controller is built.
        """
        chosen: list[ControllerEntry] = []
        for wanted in names:
            matches = [e for e in self.entries if e.label == wanted]
            if not matches:
                matches = [e for e in self.entries if e.name == wanted]
            if not matches:
                overrides = copy.deepcopy(self.controller_overrides.get(wanted, {}))
                matches = [ControllerEntry(wanted, wanted, overrides, source="--controllers")]
            for m in matches:
                if m not in chosen:
                    chosen.append(m)
        return _replace(self, entries=tuple(chosen))

    def with_duration(self, duration_s: float) -> "TrialConfig":
        """A copy running ``duration_s`` seconds; the metrics window is clipped to it."""
        t0, t1 = self.metrics.window_s
        window = (min(t0, duration_s), min(t1, duration_s))
        quiet = self.metrics.quiet_window_s
        if quiet is not None and quiet[1] > duration_s:
            quiet = None
        return _replace(self, duration_s=duration_s,
                        metrics=MetricsConfig(window, quiet, self.metrics.flyaway_m, self.metrics.crash_tilt_deg,
                                              min(self.metrics.airborne_after_s, duration_s)))


def _replace(cfg: TrialConfig, **changes: Any) -> TrialConfig:
    from dataclasses import replace
    return replace(cfg, **changes)


def _sines(sec: Section, key: str) -> tuple[tuple[int, float, float, float], ...]:
    raw = sec.raw(key, [])
    out = []
    if not isinstance(raw, list):
        raise sec.error(key, "must be a list of [axis, amplitude, freq_hz, phase_rad] lists")
    for i, item in enumerate(raw):
        if (not isinstance(item, list) or len(item) != 4
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in item)
                or int(item[0]) not in (0, 1, 2) or item[0] != int(item[0])):
            raise sec.error(f"{key}[{i}]", f"must be [axis 0..2, amplitude, freq_hz, phase_rad], got {item!r}")
        if not all(math.isfinite(float(v)) for v in item):
            raise sec.error(f"{key}[{i}]", "must contain finite numbers only")
        out.append((int(item[0]), float(item[1]), float(item[2]), float(item[3])))
    return tuple(out)


def _overrides(sec: Section) -> dict[str, Any]:
    """Controller overrides as the registry takes them: nested tables of the controller file's keys
    (``feedback.tr95_s = 2.0`` in TOML is ``{"feedback": {"tr95_s": 2.0}}``); checked by the registry."""
    out: dict[str, Any] = {}
    for key in list(sec.keys()):
        value = sec.raw(key)
        if isinstance(value, dict):
            out[key] = _overrides(sec.section(key))
            continue
        if not isinstance(value, (bool, int, float, str)):
            raise sec.error(key, f"controller override must be a number, a string or true/false, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise sec.error(key, "must be finite")
        out[key] = value
    return out


def _merge_overrides(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    return _merge(base, over)


def _is_plain_name(name: str) -> bool:
    """A trial name that is safe as one path component (no separators, no leading dot, printable)."""
    return bool(name) and not name.startswith(".") and all(c.isalnum() or c in "_-. ()+" for c in name)


def load_trial(name_or_path: str | Path) -> TrialConfig:
    """Read and check a trial file (preset name under configs/trials/ or a path).

    Raises ConfigError naming the file, the key and the reason for anything wrong, including the
    wind table (checked by building it once with plant_sim.wind.load_wind) and unknown keys.
    """
    path = resolve_config(name_or_path, "trials")
    root = _load_with_base(path)
    name = root.string("name", path.stem)
    if not _is_plain_name(name):
        raise root.error("name", f"must be a plain name (letters, digits, '_', '-', '.', spaces; no path "
                                 f"separators, not starting with '.'), got {name!r}: it names output folders")
    description = root.string("description", "")
    duration = root.positive("duration_s")
    seed = root.integer("seed", 0, min=0)
    controller_names = root.raw("controllers", [])
    if not isinstance(controller_names, list) or not all(isinstance(c, str) and c for c in controller_names):
        raise root.error("controllers", f"must be a list of controller names, got {controller_names!r}")
    takeoff_s = root.number("takeoff_s", 12.0, min=0.0)
    land_at_end = root.boolean("land_at_end", True)

    veh = root.section("vehicle", required=False)
    vehicle = veh.string("name", "mk_quad")
    if vehicle.endswith(".toml") and not Path(vehicle).is_absolute():
        vehicle = str((path.parent / vehicle).resolve())
    attitude_eso = veh.boolean("attitude_eso", False)
    att_choices = ("px4", "tsmc_gndob", "dsc")   # plant_sim.autopilot.custom_attitude.ATTITUDE_CONTROLLERS
    attitude_controller = veh.string("attitude_controller", None, choices=att_choices) \
        if veh.has("attitude_controller") else None
    veh.done()

    wind_raw = root.raw("wind", {})
    if not isinstance(wind_raw, dict):
        raise root.error("wind", f"must be a table, got {type(wind_raw).__name__}")

    lk = root.section("link", required=False)
    link = LinkConfig(
        uplink_delay_s=lk.number("uplink_delay_ms", 40.0, min=0.0, max=10_000.0) / 1000.0,
        downlink_delay_s=lk.number("downlink_delay_ms", 0.0, min=0.0, max=10_000.0) / 1000.0,
        jitter_s=lk.number("jitter_ms", 0.0, min=0.0, max=10_000.0) / 1000.0,
        loss=lk.number("loss", 0.0, min=0.0, max=1.0),
    )
    lk.done()

    mocap_raw = root.raw("mocap", {})
    if not isinstance(mocap_raw, dict):
        raise root.error("mocap", "must be a table")
    mocap_fields = _mocap_fields()
    for key, value in mocap_raw.items():
        if key not in mocap_fields:
            raise ConfigError(path, f"mocap.{key}", "unknown key (known keys: " + ", ".join(sorted(mocap_fields)) + ")")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ConfigError(path, f"mocap.{key}", f"must be a finite number >= 0, got {value!r}")
        if key == "rate_hz" and not value > 0:
            raise ConfigError(path, f"mocap.{key}", f"must be > 0, got {value!r}")

    dist = root.section("disturbance", required=False)
    disturbance = DisturbanceConfig(
        force_ned_N=dist.vector("force_ned_N", 3, [0.0, 0.0, 0.0]),
        torque_frd_Nm=dist.vector("torque_frd_Nm", 3, [0.0, 0.0, 0.0]),
        force_sines=_sines(dist, "force_sines"),
        torque_sines=_sines(dist, "torque_sines"),
        start_s=dist.number("start_s", 0.0, min=0.0),
    )
    dist.done()

    ref = root.section("reference", required=False)
    kind = ref.string("kind", "hover", choices=REFERENCE_KINDS)
    position = ref.vector("position_ned", 3, [0.0, 0.0, -1.0])
    if position[2] > -0.2:
        raise ref.error("position_ned", f"the hover point must be at least 0.2 m up (NED z <= -0.2, got {position[2]:g})")
    reference = ReferenceConfig(
        kind=kind,
        position_ned=position,
        yaw_rad=math.radians(ref.number("yaw_deg", 0.0, min=-180.0, max=180.0)),
        step_time_s=ref.number("step_time_s", 0.0, min=0.0),
        step_to_ned=ref.vector("step_to_ned", 3, list(position)),
        start_time_s=ref.number("start_time_s", 0.0, min=0.0),
        radius_m=ref.number("radius_m", 15.0, min=0.0),
        omega_rad_s=ref.number("omega_rad_s", 0.2),
        climb_m_s=ref.number("climb_m_s", 0.5),
    )
    ref.done()
    if kind == "step" and reference.step_to_ned[2] > -0.2:
        raise ConfigError(path, "reference.step_to_ned", "the step target must be at least 0.2 m up")

    met = root.section("metrics", required=False)
    window = met.vector("window_s", 2, [min(20.0, duration), duration], check=lambda v: v >= 0.0,
                        check_reason="times must be >= 0")
    if not window[0] < window[1]:
        raise met.error("window_s", f"must be [start, end] with start < end (got {list(window)})")
    if window[1] > duration + 1e-9:
        raise met.error("window_s", f"ends at {window[1]:g} s, after duration_s = {duration:g} s")
    quiet = None
    if met.has("quiet_window_s"):
        q = met.vector("quiet_window_s", 2, check=lambda v: v >= 0.0, check_reason="times must be >= 0")
        if not q[0] < q[1] <= duration:
            raise met.error("quiet_window_s", f"must be [start, end] with start < end <= duration_s (got {list(q)})")
        quiet = (q[0], q[1])
    metrics = MetricsConfig(
        window_s=(window[0], window[1]), quiet_window_s=quiet,
        flyaway_m=met.positive("flyaway_m", 3.0),
        crash_tilt_deg=met.number("crash_tilt_deg", 70.0, min=1.0, max=180.0),
        airborne_after_s=met.number("airborne_after_s", min(10.0, duration), min=0.0),
    )
    met.done()

    cal = root.section("calibration", required=False)
    drag_gain = cal.positive("drag_gain", 1.0)
    cal.done()

    per_controller = root.section("controller", required=False)
    overrides_by_name: dict[str, dict[str, Any]] = {}
    for cname in list(per_controller.keys()):
        overrides_by_name[cname] = _overrides(per_controller.section(cname))

    entries: list[ControllerEntry] = [ControllerEntry(c, c, copy.deepcopy(overrides_by_name.get(c, {})))
                                      for c in controller_names]
    for index, run in enumerate(root.sections("run")):
        cname = run.string("controller")
        label = run.string("label", cname)
        over = copy.deepcopy(overrides_by_name.get(cname, {}))
        if run.has("overrides"):
            over = _merge_overrides(over, _overrides(run.section("overrides")))
        eso = run.boolean("attitude_eso", None) if run.has("attitude_eso") else None
        att = run.string("attitude_controller", None, choices=att_choices) if run.has("attitude_controller") else None
        run.done()
        if any(e.label == label for e in entries):
            raise run.error("label", f"duplicate run label {label!r}")
        entries.append(ControllerEntry(label, cname, over, eso, source=f"run[{index}].controller",
                                       attitude_controller=att))
    if not entries:
        raise root.error("controllers", "no controllers: give `controllers = [...]` or [[run]] tables")
    root.done()

    cfg = TrialConfig(
        name=name, file=path, description=description, duration_s=duration, seed=seed,
        vehicle=vehicle, attitude_eso=attitude_eso, wind=wind_raw, link=link, mocap=dict(mocap_raw),
        disturbance=disturbance, reference=reference, metrics=metrics, drag_gain=drag_gain,
        entries=tuple(entries), takeoff_s=takeoff_s, land_at_end=land_at_end, controller_overrides=overrides_by_name,
        attitude_controller=attitude_controller,
    )
    _check_wind(cfg)
    vehicle_params(cfg)  # a bad vehicle preset/file fails now, naming its own file and key
    return cfg


def _mocap_fields() -> set[str]:
    """Keys a trial's [mocap] table may set: the fields of plant_sim.params.MocapParams."""
    from dataclasses import fields

    from plant_sim.params import MocapParams
    return {f.name for f in fields(MocapParams)}


def _check_wind(cfg: TrialConfig) -> None:
    """Build the wind once so a bad [wind] table fails at load time with the sim's message."""
    if not cfg.wind:
        return
    from plant_sim.wind import load_wind
    load_wind(cfg.wind_section(), cfg.seed)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``: tables merge key by key, everything else (lists too) replaces."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _load_with_base(path: Path, depth: int = 0) -> Section:
    """Parse a trial file; ``base = "other_trial"`` inherits that file's tables (this file wins).

    Inheritance keeps derived trials (e.g. Table V's) on exactly the canonical scenario, including the
    calibrated drag gain. ``[[run]]`` and ``controllers`` are not inherited.
    """
    root = load_toml(path)
    if not root.has("base"):
        return root
    base_name = root.string("base")
    if depth > 4:
        raise root.error("base", "trial inheritance is nested too deep (a cycle?)")
    base_path = resolve_config(base_name if not base_name.endswith(".toml") else path.parent / base_name, "trials")
    if Path(base_path).resolve() == Path(path).resolve():
        raise root.error("base", "a trial cannot be its own base")
    base = _load_with_base(Path(base_path), depth + 1)
    base_data = {k: v for k, v in base._data.items() if k not in ("run", "controllers", "base", "name", "description")}
    own = {k: v for k, v in root._data.items() if k != "base"}
    return Section(_merge(base_data, own), Path(path), "")


# --- the vehicle a trial flies --------------------------------------------------------------------

#: The [aero] keys the calibration gain multiplies (every air-relative drag term, so force and the
#: centre-of-pressure torque scale together): the ONE calibrated constant of the project.
DRAG_KEYS = ("drag_linear_Ns_per_m", "drag_quadratic_Ns2_per_m2", "rotor_drag_coeff_Ns_per_m")


def vehicle_document(cfg: TrialConfig) -> tuple[dict[str, Any], Path]:
    """The vehicle TOML as a dict with the trial's drag gain and [mocap] overrides applied.

    The same document builds the fast runner's VehicleParams and is written to a file for the
    real-time ``plant-sim serve --vehicle FILE``, so both modes fly the identical vehicle.
    """
    from plant_sim.params import vehicle_document as _vehicle_file

    doc, path = _vehicle_file(cfg.vehicle)   # a variant's ``base`` already merged in
    aero = doc.get("aero")
    if cfg.drag_gain != 1.0 and isinstance(aero, dict):
        for key in DRAG_KEYS:
            value = aero.get(key)
            if isinstance(value, list):
                aero[key] = [float(v) * cfg.drag_gain for v in value]
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                aero[key] = float(value) * cfg.drag_gain
    if cfg.mocap:
        mocap = doc.setdefault("mocap", {})
        if isinstance(mocap, dict):
            mocap.update(cfg.mocap)
    return doc, Path(path)


def vehicle_params(cfg: TrialConfig):
    """plant_sim VehicleParams of the trial's vehicle (drag gain and mocap overrides applied)."""
    from plant_sim.params import vehicle_from_section

    doc, path = vehicle_document(cfg)
    return vehicle_from_section(Section(doc, path, ""), path.stem)


def nominal_vehicle_params(cfg: TrialConfig):
    """The vehicle as the ground station knows it (mass, thrust curve): the preset, unmodified."""
    from plant_sim.params import load_vehicle

    return load_vehicle(cfg.vehicle)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(doc: dict[str, Any]) -> str:
    """Serialize a dict of scalars, lists and (nested) tables to TOML (enough for config files)."""
    lines: list[str] = []

    def emit(table: dict[str, Any], prefix: str) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)
                   and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        if prefix and scalars:
            lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        if scalars:
            lines.append("")
        for k, v in table.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                emit(v, name)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for item in v:
                    lines.append(f"[[{name}]]")
                    for ik, iv in item.items():
                        lines.append(f"{ik} = {_toml_value(iv)}")
                    lines.append("")

    emit(doc, "")
    return "\n".join(lines) + "\n"
