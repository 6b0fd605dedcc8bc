"""Vehicle platforms: airframe, rotor and flight-controller tuning of one multirotor.

A platform is read from `config/platforms/<name>.yaml` (or any YAML path) and validated; the
presets are the seed's four vehicles (ch. 4: Flexbot micro quadcopter and micro hexacopter,
then 3D-printed brushless quad and hexa frames). Each preset file says where each number
comes from (datasheet, published identification, or estimate) in its `sources` mapping.

Body frame: base_link, FLU, origin at the centre of mass. Rotor model: thrust
f_i = k_f w_i^2 along body +z, drag torque Q_i = k_m w_i^2 opposite to the rotor's spin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.util.paths import config_dir

FRAMES = ("quad_plus", "quad_x", "hexa")


class PlatformError(ValueError):
    """A platform file that is missing, unreadable or physically inconsistent."""


@dataclass(frozen=True)
class RateTuning:
    """Onboard attitude (angle) and body-rate controller gains, per axis (roll, pitch, yaw).

    The rate loop commands angular acceleration (gains in 1/s, 1/s^2), the controller
    multiplies by the inertia: the gains are bandwidths, independent of the vehicle's size.
    """

    angle_p_1_s: tuple[float, float, float] = (6.0, 6.0, 3.0)
    rate_p_1_s: tuple[float, float, float] = (20.0, 20.0, 10.0)
    rate_i_1_s2: tuple[float, float, float] = (10.0, 10.0, 5.0)
    rate_d: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_rate_rad_s: tuple[float, float, float] = (4.0, 4.0, 3.0)
    rate_integral_limit_rad: tuple[float, float, float] = (0.5, 0.5, 0.5)

    def __post_init__(self) -> None:
        for f in fields(self):
            values = getattr(self, f.name)
            if len(values) != 3 or not all(math.isfinite(v) and v >= 0 for v in values):
                raise PlatformError(f"flight_controller.{f.name} needs 3 finite values >= 0, "
                                    f"got {values}")
            object.__setattr__(self, f.name, tuple(float(v) for v in values))


@dataclass(frozen=True)
class Platform:
    """A multirotor: mass properties, geometry, rotors, motors, drag, FC tuning."""

    name: str
    frame: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    arm_length_m: float
    thrust_coefficient_n_s2: float  # k_f [N/(rad/s)^2]
    torque_coefficient_n_m_s2: float  # k_m [N m/(rad/s)^2]
    motor_time_constant_s: float
    max_rotor_speed_rad_s: float
    linear_drag_n_s_m: tuple[float, float, float]  # body-frame linear drag coefficients
    body_size_m: tuple[float, float, float]  # collision box (x, y, z), centred on the CoM
    description: str = ""
    tuning: RateTuning = field(default_factory=RateTuning)
    sources: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise PlatformError(f"platform {self.name!r}: frame {self.frame!r} is not one of "
                                f"{list(FRAMES)}")
        positive = ("mass_kg", "arm_length_m", "thrust_coefficient_n_s2",
                    "torque_coefficient_n_m_s2", "motor_time_constant_s",
                    "max_rotor_speed_rad_s")
        for key in positive:
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise PlatformError(f"platform {self.name!r}: {key} must be a positive "
                                    f"number, got {value!r}")
            object.__setattr__(self, key, float(value))
        for key, allow_zero in (("inertia_kg_m2", False), ("linear_drag_n_s_m", True),
                                ("body_size_m", False)):
            values = getattr(self, key)
            ok = len(values) == 3 and all(
                math.isfinite(v) and (v >= 0 if allow_zero else v > 0) for v in values)
            if not ok:
                raise PlatformError(f"platform {self.name!r}: {key} needs 3 finite values "
                                    f"{'>= 0' if allow_zero else '> 0'}, got {values}")
            object.__setattr__(self, key, tuple(float(v) for v in values))
        ixx, iyy, izz = self.inertia_kg_m2
        if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
            raise PlatformError(f"platform {self.name!r}: inertia {self.inertia_kg_m2} "
                                "violates the triangle inequality of a rigid body")
        if self.hover_thrust_fraction >= 0.9:
            raise PlatformError(f"platform {self.name!r} cannot hover: it needs "
                                f"{self.hover_thrust_fraction:.0%} of its maximum thrust")

    @property
    def rotor_count(self) -> int:
        return 6 if self.frame == "hexa" else 4

    @property
    def max_rotor_thrust_n(self) -> float:
        return self.thrust_coefficient_n_s2 * self.max_rotor_speed_rad_s ** 2

    @property
    def max_thrust_n(self) -> float:
        """The maximum collective thrust: every rotor at full speed."""
        return self.rotor_count * self.max_rotor_thrust_n

    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY_M_S2

    @property
    def hover_thrust_fraction(self) -> float:
        """The thrust command (fraction of the maximum) that balances m*g at level attitude."""
        return self.weight_n / self.max_thrust_n

    @property
    def max_thrust_accel_m_s2(self) -> float:
        """Maximum collective thrust / mass (what a ground-station controller needs)."""
        return self.max_thrust_n / self.mass_kg

    def with_frame(self, frame: str) -> Platform:
        """The same vehicle with another rotor arrangement (same rotors and arm length)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values["frame"] = frame
        return Platform(**values)


def _tuple3(data: dict[str, Any], key: str, where: str) -> tuple[float, float, float]:
    value = data.get(key)
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise PlatformError(f"{where}: {key} must be a list of 3 numbers, got {value!r}")
    try:
        return tuple(float(v) for v in value)  # type: ignore[return-value]
    except (TypeError, ValueError):
        raise PlatformError(f"{where}: {key} must be a list of 3 numbers, got {value!r}") \
            from None


def platform_from_dict(data: Any, where: str = "platform") -> Platform:
    """A Platform from a parsed platform YAML mapping (see config/platforms/)."""
    if not isinstance(data, dict):
        raise PlatformError(f"{where}: a platform file must be a mapping")
    required = ("name", "frame", "mass_kg", "inertia_kg_m2", "arm_length_m",
                "thrust_coefficient_n_s2", "torque_coefficient_n_m_s2",
                "motor_time_constant_s", "max_rotor_speed_rad_s", "linear_drag_n_s_m",
                "body_size_m")
    missing = [key for key in required if key not in data]
    if missing:
        raise PlatformError(f"{where}: missing {', '.join(missing)}")
    fc = data.get("flight_controller") or {}
    if not isinstance(fc, dict):
        raise PlatformError(f"{where}: flight_controller must be a mapping")
    tuning_keys = {f.name for f in fields(RateTuning)}
    unknown = set(fc) - tuning_keys
    if unknown:
        raise PlatformError(f"{where}: unknown flight_controller keys {sorted(unknown)}")
    sources = data.get("sources") or {}
    try:
        return Platform(
            name=str(data["name"]), frame=str(data["frame"]),
            mass_kg=float(data["mass_kg"]),
            inertia_kg_m2=_tuple3(data, "inertia_kg_m2", where),
            arm_length_m=float(data["arm_length_m"]),
            thrust_coefficient_n_s2=float(data["thrust_coefficient_n_s2"]),
            torque_coefficient_n_m_s2=float(data["torque_coefficient_n_m_s2"]),
            motor_time_constant_s=float(data["motor_time_constant_s"]),
            max_rotor_speed_rad_s=float(data["max_rotor_speed_rad_s"]),
            linear_drag_n_s_m=_tuple3(data, "linear_drag_n_s_m", where),
            body_size_m=_tuple3(data, "body_size_m", where),
            description=str(data.get("description", "")),
            tuning=RateTuning(**{k: _tuple3(fc, k, f"{where}: flight_controller")
                                 for k in fc}),
            sources=tuple((str(k), str(v)) for k, v in dict(sources).items()),
        )
    except (TypeError, ValueError) as exc:
        if isinstance(exc, PlatformError):
            raise
        raise PlatformError(f"{where}: {exc}") from None


def platforms_dir() -> Path:
    return config_dir() / "platforms"


def preset_names() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in platforms_dir().glob("*.yaml")))


def load_platform(name_or_path: str) -> Platform:
    """A preset by name (`micro_quad`) or a platform YAML file by path."""
    text = str(name_or_path)
    path = Path(text) if ("/" in text or text.endswith(".yaml")) else \
        platforms_dir() / f"{text}.yaml"
    if not path.is_file():
        raise PlatformError(f"no platform {text!r} (presets: {', '.join(preset_names())}; "
                            "or give a path to a platform YAML)")
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise PlatformError(f"cannot read platform file {path}: {exc}") from None
    return platform_from_dict(data, str(path))
