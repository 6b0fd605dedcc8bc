"""Platform presets (the seed's four vehicles) load, are physically sound and documented."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from uav_corridor.common.platform import (
    FRAMES,
    PlatformError,
    load_platform,
    platform_from_dict,
    platforms_dir,
    preset_names,
)

PRESETS = ("micro_quad", "micro_hexa", "brushless_quad", "brushless_hexa")


def test_the_four_seed_vehicles_are_presets() -> None:
    assert set(PRESETS) <= set(preset_names())


@pytest.mark.parametrize("name", PRESETS)
def test_preset_is_flyable_and_every_number_has_a_source(name: str) -> None:
    p = load_platform(name)
    assert p.name == name
    assert p.frame in FRAMES
    assert 0.2 < p.hover_thrust_fraction < 0.6  # room to climb and to manoeuvre
    assert p.max_thrust_n == pytest.approx(p.rotor_count * p.thrust_coefficient_n_s2
                                           * p.max_rotor_speed_rad_s ** 2)
    assert p.max_thrust_accel_m_s2 == pytest.approx(p.max_thrust_n / p.mass_kg)
    documented = dict(p.sources)
    for key in ("mass_kg", "inertia_kg_m2", "arm_length_m", "thrust_coefficient_n_s2",
                "torque_coefficient_n_m_s2", "motor_time_constant_s", "max_rotor_speed_rad_s"):
        assert documented.get(key), f"{name}: no source for {key}"


def test_presets_cover_the_three_frames() -> None:
    assert {load_platform(n).frame for n in PRESETS} == {"quad_plus", "quad_x", "hexa"}
    assert load_platform("micro_quad").frame == "quad_plus"  # the seed's "+" (ch. 1.3.1)


def test_loads_a_platform_file_by_path(tmp_path: Path) -> None:
    data = yaml.safe_load((platforms_dir() / "micro_quad.yaml").read_text())
    data["mass_kg"] = 0.05
    path = tmp_path / "heavier.yaml"
    path.write_text(yaml.safe_dump(data))
    assert load_platform(str(path)).mass_kg == 0.05


def _preset_data() -> dict:
    return yaml.safe_load((platforms_dir() / "micro_quad.yaml").read_text())


@pytest.mark.parametrize(("change", "match"), [
    ({"frame": "octo"}, "frame 'octo' is not one of"),
    ({"mass_kg": -1.0}, "mass_kg must be a positive number"),
    ({"inertia_kg_m2": [1e-5, 1e-5]}, "inertia_kg_m2 must be a list of 3 numbers"),
    ({"inertia_kg_m2": [1e-5, 1e-5, 1e-3]}, "triangle inequality"),
    ({"mass_kg": 1.0}, "cannot hover"),
    ({"linear_drag_n_s_m": [0.0, -0.1, 0.0]}, "linear_drag_n_s_m needs 3 finite values >= 0"),
    ({"flight_controller": {"rate_pp": [1, 1, 1]}}, "unknown flight_controller keys"),
    ({"flight_controller": {"rate_p_1_s": [1, -1, 1]}}, "rate_p_1_s needs 3 finite values"),
])
def test_invalid_platforms_are_rejected_with_the_reason(change: dict, match: str) -> None:
    data = {**_preset_data(), **change}
    with pytest.raises(PlatformError, match=match):
        platform_from_dict(data)


def test_missing_keys_and_unknown_presets_say_what_is_wrong() -> None:
    data = _preset_data()
    del data["arm_length_m"]
    with pytest.raises(PlatformError, match="missing arm_length_m"):
        platform_from_dict(data)
    with pytest.raises(PlatformError, match=r"no platform .nope.*micro_quad"):
        load_platform("nope")


def test_with_frame_keeps_the_rotors() -> None:
    quad = load_platform("micro_quad")
    x = quad.with_frame("quad_x")
    assert x.frame == "quad_x" and x.max_thrust_n == quad.max_thrust_n
    hexa = quad.with_frame("hexa")
    assert hexa.rotor_count == 6 and hexa.max_thrust_n == pytest.approx(1.5 * quad.max_thrust_n)
