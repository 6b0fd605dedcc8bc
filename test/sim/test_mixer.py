"""Mixers derived from the rotor geometry: every axis independent, signs as the seed says."""

from __future__ import annotations

import numpy as np
import pytest

from uav_corridor.sim.mixer import CCW, CW, Mixer, MixerError, Rotor, rotor_layout

KAPPA = 0.01  # k_m / k_f [m]


@pytest.mark.parametrize("frame", ["quad_plus", "quad_x", "hexa"])
def test_mixer_inverts_the_allocation(frame: str) -> None:
    mixer = Mixer(rotor_layout(frame, 0.1), KAPPA)
    assert np.allclose(mixer.allocation @ mixer.matrix, np.eye(4), atol=1e-12)
    spins = [r.spin for r in mixer.rotors]
    assert sum(spins) == 0  # as many clockwise as counter-clockwise rotors


def test_plus_layout_is_the_seeds() -> None:
    rotors = rotor_layout("quad_plus", 0.2)
    front, rear, right, left = rotors
    assert (front.x_m, front.spin) == (pytest.approx(0.2), CW)
    assert (rear.x_m, rear.spin) == (pytest.approx(-0.2), CW)
    assert (right.y_m, right.spin) == (pytest.approx(-0.2), CCW)
    assert (left.y_m, left.spin) == (pytest.approx(0.2), CCW)


@pytest.mark.parametrize("frame", ["quad_plus", "quad_x", "hexa"])
def test_moment_signs(frame: str) -> None:
    """+Mx (roll right) loads the left rotors, +My (nose down) the rear ones, +Mz (yaw left)
    the clockwise ones, whose reaction torque turns the frame counter-clockwise."""
    mixer = Mixer(rotor_layout(frame, 0.1), KAPPA)
    hover = [1.0] * mixer.rotor_count
    for axis, select in ((1, lambda r: r.y_m), (2, lambda r: -r.x_m),
                         (3, lambda r: -r.spin)):
        wrench = [mixer.rotor_count * 1.0, 0.0, 0.0, 0.0]
        wrench[axis] = 0.005
        f = mixer.mix(*wrench, 0.0, 10.0)
        delta = np.array(f) - hover
        for rotor, d in zip(mixer.rotors, delta, strict=True):
            if abs(select(rotor)) > 1e-9:
                assert np.sign(d) == np.sign(select(rotor)), (frame, axis, rotor)
        assert np.allclose(mixer.wrench(f), wrench, atol=1e-9)


def test_saturation_keeps_attitude_before_thrust_and_thrust_before_yaw() -> None:
    mixer = Mixer(rotor_layout("quad_x", 0.1), KAPPA)
    # full collective with a roll moment: collective gives way, roll is kept
    f = mixer.mix(4 * 1.0, 0.02, 0.0, 0.0, 0.0, 1.0)
    assert max(f) <= 1.0 and min(f) >= 0.0
    fz, mx, _, _ = mixer.wrench(f)
    assert mx == pytest.approx(0.02) and fz < 4.0
    # a yaw demand the rotors cannot give is scaled, thrust and roll are kept
    f = mixer.mix(2.0, 0.01, 0.0, 0.5, 0.0, 1.0)
    fz, mx, _, mz = mixer.wrench(f)
    assert fz == pytest.approx(2.0) and mx == pytest.approx(0.01) and 0 < mz < 0.5
    assert all(0.0 <= v <= 1.0 for v in f)
    # an impossible roll demand is scaled into range, never outside the rotor limits
    f = mixer.mix(2.0, 5.0, 0.0, 0.0, 0.0, 1.0)
    assert all(0.0 <= v <= 1.0 for v in f) and mixer.wrench(f)[1] > 0


def test_degenerate_layouts_are_rejected() -> None:
    coaxial = (Rotor(0.1, 0.0, CW), Rotor(0.1, 0.0, CCW), Rotor(-0.1, 0.0, CW),
               Rotor(-0.1, 0.0, CCW))
    with pytest.raises(MixerError, match="rank < 4"):
        Mixer(coaxial, KAPPA)
    with pytest.raises(MixerError, match="unknown frame 'tri'"):
        rotor_layout("tri", 0.1)
    with pytest.raises(MixerError, match="arm length must be positive"):
        rotor_layout("quad_x", 0.0)
