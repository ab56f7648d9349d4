"""The reader of an arm's description file (TOML): every section and key checked, values in SI units.

:meth:`ArmParams.load <arm5_pin.description.params.ArmParams.load>` and
:meth:`~arm5_pin.description.params.ArmParams.from_toml` read a file through this module; the
objects it builds are those of :mod:`.params`. Units are part of the key names in the file
(``a_m``, ``alpha_deg``, ...); a bad value raises a :class:`~arm5_pin.exceptions.ParamsError`
that names the field (``joints[0].alpha_deg``) and the file.

The geometry comes from one of two places:

* ``[[joints]]`` rows with a DH row each (``a_m``, ``alpha_deg``, ``d_m``,
  ``theta_offset_deg``), limits and, optionally, a ``[joints.servo]`` calibration;
* a ``[urdf]`` section: ``file = "my_arm.urdf"`` (relative to the TOML file), ``tip``,
  ``base``, ``locked`` (a table joint -> value in rad or m, or a list of joint names locked at
  their neutral value), ``package_dirs`` and ``meshes`` (``"check"``, the default, or
  ``"ignore"`` to read the kinematics of a URDF whose meshes are not at hand), ``srdf`` (an SRDF
  file whose ``disable_collisions`` pairs the self-collision check leaves out, relative to the
  TOML file, or ``false``; default: the one beside the URDF, if any); names and
  limits then come from the URDF (see :mod:`arm5_pin.description.urdf_source`), servos from ``[servos.<joint>]`` tables.

Optional sections for either: ``[limits.<joint>]`` overrides (``lower_deg``/``upper_deg``, or
``_m`` for prismatic joints, ``velocity_rad_s``/``velocity_m_s``, ``acceleration_rad_s2``/
``acceleration_m_s2``, ``effort_nm``), ``[tool]`` (the tool centre point: ``name``,
``xyz_m``, ``rpy_deg`` relative to the tip frame, ``approach_axis``, the tool frame's axis
that ``position+axis`` IK points, default z, and the payload ``payload_kg``, ``payload_com_m`` in
the tool frame), ``[power]`` (the servo supply: ``voltage_v``, ``current_a``, see
:mod:`.servos`) and ``[controller]``. DH rows may carry ``[joints.inertial]`` (mass, centre of mass
and inertia of the link, see :mod:`.inertial`; else the generated URDF's estimate), and servo
tables (``[joints.servo]``, ``[servos.<joint>]``) a servo model: ``model = "MG996R"`` from the
catalogue with ``voltage_v``, or a ``[.model]`` table of its values (:mod:`.servos`); a
``[servos.<joint>]`` table may hold the model alone, or describe a serial bus servo (``bus =
"feetech"``, ``id``, ``model``, ``direction``, ``zero_tick``, ``min_tick``/``max_tick``, with the
bus in ``[bus]``: see :mod:`.bus`).

Example:
    >>> row = {"name": "j1", "a_m": 0.1, "alpha_deg": 0.0, "d_m": 0.0, "lower_deg": -90.0,
    ...        "upper_deg": 90.0, "velocity_rad_s": 1.0}
    >>> arm = ArmParams.from_dict({"arm": {"name": "one"}, "joints": [row]})
    >>> arm.joint_names, round(float(arm.upper[0]), 4), arm.joints[0].limit_origin("effort")
    (['j1'], 1.5708, 'default')
    >>> ArmParams.from_dict({"arm": {"name": "one"}, "joints": [{**row, "a_m": "long"}]})
    Traceback (most recent call last):
    ...
    arm5_pin.exceptions.ParamsError: joints[0].a_m: expected a number, got 'long'

"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParamsError
from .bus import check_limits_in_range, parse_bus, parse_bus_servo
from .inertial import check_mass, parse_inertial
from .params import (
    _NO_POWER,
    PULSE_RANGE_US,
    SERVO_PINS,
    WATCHDOG_ACTIONS,
    ArmParams,
    ControllerSpec,
    DHRow,
    JointLimits,
    JointSpec,
    Missing,
    ServoCalibration,
    ToolSpec,
    missing_dh,
    missing_servo,
)
from .servos import MODEL_KEYS, PowerSpec, ServoModel, parse_power, parse_servo_model
from .srdf import srdf_for
from .urdf_source import ACCELERATION_PER_VELOCITY, UrdfChain, load_urdf

_TOP_KEYS = {"arm", "controller", "joints", "urdf", "tool", "limits", "servos", "power", "bus"}
_ARM_KEYS = {"name"}
_CONTROLLER_KEYS = {"baud", "watchdog_ms", "watchdog_action"}
_JOINT_REQUIRED = {
    "name",
    "a_m",
    "alpha_deg",
    "d_m",
    "lower_deg",
    "upper_deg",
    "velocity_rad_s",
}
_JOINT_OPTIONAL = {
    "theta_offset_deg": 0.0,
    "acceleration_rad_s2": 20.0,
    "effort_nm": 1.0,
    "servo": None,
    "inertial": None,
}
_URDF_KEYS = {"file", "tip", "base", "locked", "package_dirs", "meshes", "srdf"}
_TOOL_KEYS = {"name", "xyz_m", "rpy_deg", "approach_axis", "payload_kg", "payload_com_m"}
_LIMIT_KEYS_REVOLUTE = {"lower_deg", "upper_deg", "velocity_rad_s", "acceleration_rad_s2", "effort_nm"}
_LIMIT_KEYS_PRISMATIC = {"lower_m", "upper_m", "velocity_m_s", "acceleration_m_s2", "effort_n"}
_SERVO_KEYS = {"pin", "angle_deg", "pulse_us"}


def _check_keys(table: Any, field: str, required: set[str], optional: set[str], source: str | None) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ParamsError(field, f"expected a table, got {type(table).__name__}", source)
    unknown = sorted(set(table) - required - optional)
    if unknown:
        allowed = ", ".join(sorted(required | optional))
        raise ParamsError(f"{field}.{unknown[0]}" if field else unknown[0], f"unknown key (allowed: {allowed})", source)
    missing = sorted(required - set(table))
    if missing:
        raise ParamsError(f"{field}.{missing[0]}" if field else missing[0], "missing", source)
    return table


def _number(value: Any, field: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(field, f"expected a number, got {value!r}", source)
    if not math.isfinite(value):
        raise ParamsError(field, f"must be finite, got {value!r}", source)
    return float(value)


def _positive(value: Any, field: str, source: str | None) -> float:
    x = _number(value, field, source)
    if x <= 0.0:
        raise ParamsError(field, f"must be > 0, got {value!r}", source)
    return x


def _points(value: Any, field: str, source: str | None) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) < 2:
        raise ParamsError(field, f"expected a list of two or more numbers, got {value!r}", source)
    return tuple(_number(v, f"{field}[{k}]", source) for k, v in enumerate(value))


def _string(value: Any, field: str, source: str | None) -> str:
    if not isinstance(value, str) or not value:
        raise ParamsError(field, f"expected a non-empty string, got {value!r}", source)
    return value


def _servo_parts(
    table: Any, field: str, limits: JointLimits, power: PowerSpec, source: str | None
) -> tuple[ServoCalibration | None, ServoModel | None]:
    """A servo table: its calibration (``pin``, ``angle_deg``, ``pulse_us``; all or none when a model is
    given) and its model (``model``, ``voltage_v``)."""
    _check_keys(table, field, set(), _SERVO_KEYS | MODEL_KEYS, source)
    model = parse_servo_model(table, field, power, source)
    calibration = {k: v for k, v in table.items() if k not in MODEL_KEYS}
    if model is not None and not calibration:
        return None, model
    return _parse_servo(calibration, field, limits, source), model


def _parse_servo(table: Any, field: str, limits: JointLimits, source: str | None) -> ServoCalibration:
    _check_keys(table, field, _SERVO_KEYS, set(), source)
    pin = table["pin"]
    if isinstance(pin, bool) or not isinstance(pin, int) or pin not in SERVO_PINS:
        raise ParamsError(
            f"{field}.pin", f"must be one of the timer PWM pins {sorted(SERVO_PINS)}, got {pin!r}", source
        )
    angle_deg = _points(table["angle_deg"], f"{field}.angle_deg", source)
    pulse = _points(table["pulse_us"], f"{field}.pulse_us", source)
    if len(pulse) != len(angle_deg):
        raise ParamsError(
            f"{field}.pulse_us",
            f"{len(pulse)} pulses for {len(angle_deg)} calibration angles: give one pulse per angle",
            source,
        )
    if len(angle_deg) == 2 and angle_deg[0] == angle_deg[1]:
        raise ParamsError(f"{field}.angle_deg", "the two calibration angles must differ", source)
    da = [y - x for x, y in zip(angle_deg, angle_deg[1:], strict=False)]
    if not (all(d > 0 for d in da) or all(d < 0 for d in da)):
        raise ParamsError(
            f"{field}.angle_deg",
            f"the calibration angles must be strictly ascending (or descending), got {list(angle_deg)}",
            source,
        )
    for k, p in enumerate(pulse):
        if not PULSE_RANGE_US[0] <= p <= PULSE_RANGE_US[1]:
            raise ParamsError(
                f"{field}.pulse_us[{k}]",
                f"{p} us is outside the servo range {PULSE_RANGE_US[0]:g}..{PULSE_RANGE_US[1]:g} us",
                source,
            )
    if len(pulse) == 2 and pulse[0] == pulse[1]:
        raise ParamsError(f"{field}.pulse_us", "the two calibration pulses must differ", source)
    if da[0] < 0:
        angle_deg, pulse = angle_deg[::-1], pulse[::-1]
    dp = [y - x for x, y in zip(pulse, pulse[1:], strict=False)]
    if not (all(d > 0 for d in dp) or all(d < 0 for d in dp)):
        raise ParamsError(
            f"{field}.pulse_us",
            f"not monotonic: the pulses {list(pulse)} at {list(angle_deg)} deg must all grow (or all shrink) "
            "with the angle",
            source,
        )
    servo = ServoCalibration(pin=pin, angle=tuple(math.radians(a) for a in angle_deg), pulse_us=tuple(pulse))
    for name, q in (("lower_deg", limits.lower), ("upper_deg", limits.upper)):
        p = servo.pulse_at(q)
        if not PULSE_RANGE_US[0] - 1e-9 <= p <= PULSE_RANGE_US[1] + 1e-9:
            raise ParamsError(
                f"{field}.pulse_us",
                f"the joint limit {name} = {math.degrees(q):g} deg "
                f"maps to {p:.1f} us, outside the servo range "
                f"{PULSE_RANGE_US[0]:g}..{PULSE_RANGE_US[1]:g} us",
                source,
            )
    return servo


def _parse_joint(table: Any, field: str, source: str | None, power: PowerSpec = _NO_POWER) -> JointSpec:
    _check_keys(table, field, _JOINT_REQUIRED, set(_JOINT_OPTIONAL), source)
    get = {k: table.get(k, default) for k, default in _JOINT_OPTIONAL.items()}
    name = _string(table["name"], f"{field}.name", source)
    dh = DHRow(
        a=_number(table["a_m"], f"{field}.a_m", source),
        alpha=math.radians(_number(table["alpha_deg"], f"{field}.alpha_deg", source)),
        d=_number(table["d_m"], f"{field}.d_m", source),
        theta_offset=math.radians(_number(get["theta_offset_deg"], f"{field}.theta_offset_deg", source)),
    )
    lower = _number(table["lower_deg"], f"{field}.lower_deg", source)
    upper = _number(table["upper_deg"], f"{field}.upper_deg", source)
    if lower > upper:
        raise ParamsError(
            f"{field}.lower_deg", f"lower limit {lower:g} deg is above the upper limit {upper:g} deg", source
        )
    limits = JointLimits(
        lower=math.radians(lower),
        upper=math.radians(upper),
        velocity=_positive(table["velocity_rad_s"], f"{field}.velocity_rad_s", source),
        acceleration=_positive(get["acceleration_rad_s2"], f"{field}.acceleration_rad_s2", source),
        effort=_positive(get["effort_nm"], f"{field}.effort_nm", source),
    )
    servo, model = (
        (None, None) if get["servo"] is None else _servo_parts(get["servo"], f"{field}.servo", limits, power, source)
    )
    inertial = None if get["inertial"] is None else parse_inertial(get["inertial"], f"{field}.inertial", source)
    origin = (
        ("lower", "description"),
        ("upper", "description"),
        ("velocity", "description"),
        ("acceleration", "description" if "acceleration_rad_s2" in table else "default"),
        ("effort", "description" if "effort_nm" in table else "default"),
    )
    return JointSpec(
        name=name,
        dh=dh,
        limits=limits,
        servo=servo if servo is not None else missing_servo(name),
        origin=origin,
        inertial=inertial,
        servo_model=model,
    )


def _vector3(value: Any, field: str, source: str | None) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ParamsError(field, f"expected a list of three numbers, got {value!r}", source)
    x, y, z = (_number(v, f"{field}[{k}]", source) for k, v in enumerate(value))
    return (x, y, z)


def _parse_tool(table: Any, source: str | None) -> ToolSpec:
    if table is None:
        return ToolSpec()
    _check_keys(table, "tool", set(), _TOOL_KEYS, source)
    name = _string(table.get("name", ToolSpec.name), "tool.name", source)
    xyz = _vector3(table.get("xyz_m", [0.0, 0.0, 0.0]), "tool.xyz_m", source)
    rpy = tuple(math.radians(v) for v in _vector3(table.get("rpy_deg", [0.0, 0.0, 0.0]), "tool.rpy_deg", source))
    axis = np.array(_vector3(table.get("approach_axis", [0.0, 0.0, 1.0]), "tool.approach_axis", source))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:
        raise ParamsError("tool.approach_axis", f"must be a nonzero vector, got {axis.tolist()}", source)
    axis = axis / norm
    offset = "xyz_m" in table or "rpy_deg" in table or "name" in table
    payload = check_mass(table.get("payload_kg", 0.0), "tool.payload_kg", source)
    payload_com = _vector3(table.get("payload_com_m", [0.0, 0.0, 0.0]), "tool.payload_com_m", source)
    return ToolSpec(
        name=name,
        xyz=xyz,
        rpy=(rpy[0], rpy[1], rpy[2]),
        approach_axis=(float(axis[0]), float(axis[1]), float(axis[2])),
        offset=offset,
        payload_mass=payload,
        payload_com=payload_com,
    )


def _per_joint(
    joints: list[JointSpec], table: Any, section: str, source: str | None
) -> Iterator[tuple[int, str, Any, str]]:
    """The ``[<section>.<joint>]`` tables: (joint index, joint name, entry, field name) each,
    checked to be tables of named joints."""
    if not isinstance(table, dict):
        raise ParamsError(section, f"expected tables [{section}.<joint>], got {table!r}", source)
    index = {j.name: i for i, j in enumerate(joints)}
    for name, entry in table.items():
        field = f"{section}.{name}"
        if name not in index:
            raise ParamsError(field, f"no joint named {name!r} (joints: {', '.join(index)})", source)
        yield index[name], name, entry, field


def _apply_limits(joints: list[JointSpec], table: Any, source: str | None) -> list[JointSpec]:
    """``[limits.<joint>]`` overrides."""
    if table is None:
        return joints
    for i, _name, entry, field in _per_joint(joints, table, "limits", source):
        prismatic = joints[i].type == "prismatic"
        keys = _LIMIT_KEYS_PRISMATIC if prismatic else _LIMIT_KEYS_REVOLUTE
        _check_keys(entry, field, set(), keys, source)
        lim = joints[i].limits
        conv = (lambda x: x) if prismatic else math.radians
        lo_key, hi_key = ("lower_m", "upper_m") if prismatic else ("lower_deg", "upper_deg")
        lower = conv(_number(entry[lo_key], f"{field}.{lo_key}", source)) if lo_key in entry else lim.lower
        upper = conv(_number(entry[hi_key], f"{field}.{hi_key}", source)) if hi_key in entry else lim.upper
        if lower > upper:
            raise ParamsError(f"{field}.{lo_key}", f"lower limit {lower:g} is above the upper limit {upper:g}", source)
        v_key, a_key, e_key = (
            ("velocity_m_s", "acceleration_m_s2", "effort_n")
            if prismatic
            else ("velocity_rad_s", "acceleration_rad_s2", "effort_nm")
        )
        lim = JointLimits(
            lower=lower,
            upper=upper,
            velocity=_positive(entry[v_key], f"{field}.{v_key}", source) if v_key in entry else lim.velocity,
            acceleration=_positive(entry[a_key], f"{field}.{a_key}", source) if a_key in entry else lim.acceleration,
            effort=_positive(entry[e_key], f"{field}.{e_key}", source) if e_key in entry else lim.effort,
        )
        given = {
            "lower": lo_key in entry,
            "upper": hi_key in entry,
            "velocity": v_key in entry,
            "acceleration": a_key in entry,
            "effort": e_key in entry,
        }
        origin = tuple((k, "description" if given[k] else o) for k, o in joints[i].origin) or tuple(
            (k, "description") for k in given
        )
        joints[i] = replace(joints[i], limits=lim, origin=origin)
    return joints


def _apply_servos(
    joints: list[JointSpec], table: Any, source: str | None, power: PowerSpec = _NO_POWER
) -> list[JointSpec]:
    """``[servos.<joint>]`` calibrations and servo models."""
    if table is None:
        return joints
    for i, name, entry, field in _per_joint(joints, table, "servos", source):
        if isinstance(entry, dict) and "bus" in entry:
            bus_servo = parse_bus_servo(entry, field, source)
            model = parse_servo_model({k: entry[k] for k in MODEL_KEYS if k in entry}, field, power, source)
            check_limits_in_range(bus_servo, joints[i].limits.lower, joints[i].limits.upper, field, source)
            joints[i] = replace(joints[i], bus_servo=bus_servo, servo_model=model)
            continue
        calibration, model = _servo_parts(entry, field, joints[i].limits, power, source)
        if calibration is not None:
            if isinstance(joints[i].servo, ServoCalibration):
                raise ParamsError(field, f"joint {name!r} has a [joints.servo] calibration already", source)
            joints[i] = replace(joints[i], servo=calibration)
        if model is not None:
            if joints[i].servo_model is not None:
                raise ParamsError(
                    f"{field}.model", f"joint {name!r} has a servo model in [joints.servo] already", source
                )
            joints[i] = replace(joints[i], servo_model=model)
    return joints


def _from_chain(
    chain: UrdfChain,
    name: str,
    source: str | None,
    tool: ToolSpec,
    limits: Any,
    servos: Any,
    power: PowerSpec = _NO_POWER,
) -> ArmParams:
    joints = [
        JointSpec(
            name=j.name,
            dh=missing_dh(j.name),
            servo=missing_servo(j.name),
            limits=JointLimits(
                lower=j.lower,
                upper=j.upper,
                velocity=j.velocity,
                acceleration=ACCELERATION_PER_VELOCITY * j.velocity,
                effort=j.effort if j.effort > 0.0 else 1.0,
            ),
            type=j.type,
            origin=tuple(
                (k, "default" if k in j.defaulted or k == "acceleration" else "URDF")
                for k in ("lower", "upper", "velocity", "acceleration", "effort")
            ),
        )
        for j in chain.joints
    ]
    joints = _apply_servos(_apply_limits(joints, limits, source), servos, source, power)
    return ArmParams(name=name, joints=tuple(joints), source=source, urdf=chain, tool=tool, power=power)


def _parse_urdf_section(table: Any, source: str | None) -> UrdfChain:
    _check_keys(table, "urdf", {"file"}, _URDF_KEYS - {"file"}, source)
    folder = Path(source).parent if source else Path.cwd()
    file = folder / _string(table["file"], "urdf.file", source)
    tip = _string(table["tip"], "urdf.tip", source) if "tip" in table else None
    base = _string(table["base"], "urdf.base", source) if "base" in table else None
    locked_raw = table.get("locked")
    locked: dict[str, float | None] | None = None
    if isinstance(locked_raw, dict):
        locked = {k: _number(v, f"urdf.locked.{k}", source) for k, v in locked_raw.items()}
    elif isinstance(locked_raw, list):
        locked = {_string(v, f"urdf.locked[{k}]", source): None for k, v in enumerate(locked_raw)}
    elif locked_raw is not None:
        raise ParamsError("urdf.locked", f"expected a table joint = value or a list of joint names, got {locked_raw!r}")
    dirs_raw = table.get("package_dirs", [])
    if not isinstance(dirs_raw, list):
        raise ParamsError("urdf.package_dirs", f"expected a list of folders, got {dirs_raw!r}", source)
    dirs = [folder / _string(d, f"urdf.package_dirs[{k}]", source) for k, d in enumerate(dirs_raw)]
    meshes = table.get("meshes", "check")
    if meshes not in ("check", "ignore"):
        raise ParamsError("urdf.meshes", f'expected "check" or "ignore", got {meshes!r}', source)
    if not file.is_file():
        raise ParamsError("urdf.file", f"no such file: {str(file)!r}", source)
    return load_urdf(file, tip=tip, base=base, locked=locked, package_dirs=dirs, meshes=meshes)


def _parse(data: dict[str, Any], source: str | None) -> ArmParams:
    if "urdf" in data and "joints" in data:
        raise ParamsError("urdf", "give either [[joints]] DH rows or a [urdf] section, not both", source)
    if "urdf" not in data and "joints" not in data:
        raise ParamsError("joints", "missing: give [[joints]] DH rows or a [urdf] section", source)
    _check_keys(data, "", {"arm"}, _TOP_KEYS - {"arm"}, source)
    arm = _check_keys(data["arm"], "arm", _ARM_KEYS, set(), source)
    name = _string(arm["name"], "arm.name", source)

    ctl = _check_keys(data.get("controller", {}), "controller", set(), _CONTROLLER_KEYS, source)
    baud = ctl.get("baud", ControllerSpec.baud)
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise ParamsError("controller.baud", f"expected a positive integer, got {baud!r}", source)
    watchdog = _positive(ctl.get("watchdog_ms", ControllerSpec.watchdog * 1e3), "controller.watchdog_ms", source) / 1e3
    action = ctl.get("watchdog_action", ControllerSpec.watchdog_action)
    if action not in WATCHDOG_ACTIONS:
        raise ParamsError(
            "controller.watchdog_action", f"must be one of {', '.join(WATCHDOG_ACTIONS)}, got {action!r}", source
        )
    controller = ControllerSpec(baud=baud, watchdog=watchdog, watchdog_action=action)

    tool = _parse_tool(data.get("tool"), source)
    power = parse_power(data.get("power"), source)
    bus = parse_bus(data.get("bus"), source)
    if "urdf" in data:
        chain = _parse_urdf_section(data["urdf"], source)
        params = _from_chain(chain, name, source, tool, data.get("limits"), data.get("servos"), power)
        srdf = data["urdf"].get("srdf")  # a file relative to the description, or false (none)
        if srdf is not None and not isinstance(srdf, str | bool):
            raise ParamsError("urdf.srdf", f"expected a file name or false, got {srdf!r}", source)
        if isinstance(srdf, str):
            srdf = (Path(source).parent if source else Path.cwd()) / _string(srdf, "urdf.srdf", source)
        params = replace(params, srdf=srdf_for(srdf, chain.path, chain.text, chain.name))
        joints = params.joints
    else:
        rows = data["joints"]
        if not isinstance(rows, list) or not rows:
            raise ParamsError("joints", "expected at least one [[joints]] table", source)
        parsed = [_parse_joint(row, f"joints[{i}]", source, power) for i, row in enumerate(rows)]
        limited = _apply_limits(parsed, data.get("limits"), source)
        joints = tuple(_apply_servos(limited, data.get("servos"), source, power))
        params = ArmParams(name=name, joints=joints, source=source, tool=tool, power=power)

    seen: dict[str, int] = {}
    pins: dict[int, int] = {}
    for i, j in enumerate(joints):
        if j.name in seen:
            raise ParamsError(f"joints[{i}].name", f"{j.name!r} is also the name of joints[{seen[j.name]}]", source)
        seen[j.name] = i
        if not isinstance(j.servo, ServoCalibration):
            continue
        if j.servo.pin in pins:
            raise ParamsError(
                f"joints[{i}].servo.pin", f"pin {j.servo.pin} is also used by joints[{pins[j.servo.pin]}]", source
            )
        pins[j.servo.pin] = i
    _check_bus_servos(joints, bool(pins), source)
    if pins and len(pins) != len(joints):
        first = next(j.name for j in joints if isinstance(j.servo, Missing))
        raise ParamsError(f"{first}.servo", "missing: give a servo calibration for every joint or for none", source)
    return replace(params, controller=controller, bus=bus)


def _check_bus_servos(joints: Sequence[JointSpec], pwm: bool, source: str | None) -> None:
    """Bus servos on every joint or on none, not mixed with PWM servos, one ID each, one bus kind."""
    bus = [j for j in joints if j.bus_servo is not None]
    if not bus:
        return
    if pwm:
        raise ParamsError(f"servos.{bus[0].name}.bus", "bus servos and PWM servos (pin) cannot be mixed", source)
    if len(bus) != len(joints):
        first = next(j.name for j in joints if j.bus_servo is None)
        raise ParamsError(f"servos.{first}", "missing: give a bus servo for every joint or for none", source)
    kinds = {j.bus_servo.bus for j in bus}  # type: ignore[union-attr]
    if len(kinds) > 1:
        raise ParamsError(f"servos.{bus[-1].name}.bus", f"every servo must be on one bus, got {sorted(kinds)}", source)
    ids: dict[int, str] = {}
    for j in bus:
        sid = j.bus_servo.id  # type: ignore[union-attr]
        if sid in ids:
            raise ParamsError(f"servos.{j.name}.id", f"ID {sid} is also the ID of {ids[sid]}", source)
        ids[sid] = j.name
