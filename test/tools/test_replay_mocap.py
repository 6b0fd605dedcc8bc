"""replay-mocap: recorded poses become Vicon datagrams with the recorded order and content."""

from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.cli.main import main
from uav_corridor.estimation.euroc import PoseSeries, load_vicon
from uav_corridor.protocols import vicon
from uav_corridor.tools.replay_mocap import (
    ReplayConfig,
    ViconReplayer,
    datagram,
    send_offsets_s,
)

HEADER = ("#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],"
          "q_RS_y [],q_RS_z []\n")


def series(n: int = 20) -> PoseSeries:
    rng = np.random.default_rng(4)
    t_ns = np.cumsum(rng.integers(7_800_000, 14_200_000, n)).astype(np.int64)
    quats = Rotation.random(n, random_state=5).as_quat()
    quats[::3] *= -1  # EuRoC quaternions are not sign-normalised
    return PoseSeries(t_ns, rng.uniform(-3, 3, (n, 3)), quats)


def csv_file(tmp_path: Path, s: PoseSeries) -> Path:
    lines = [HEADER] + [
        f"{t}," + ",".join(repr(float(v)) for v in (*p, q[3], q[0], q[1], q[2])) + "\n"
        for t, p, q in zip(s.t_ns, s.position_m, s.orientation_xyzw, strict=True)]
    path = tmp_path / "data.csv"
    path.write_text("".join(lines))
    return path


def same_rotation(q1: np.ndarray, q2: np.ndarray) -> bool:
    return abs(float(np.dot(q1, q2))) == pytest.approx(1.0, abs=1e-9)


def test_a_datagram_carries_the_pose_in_vicon_units() -> None:
    s = series()
    packet = vicon.decode(datagram(s, 3, 77, "quad", pad_to=1024))
    assert packet.frame_number == 77
    (obj,) = packet.objects
    assert obj.name == "quad"
    np.testing.assert_allclose(obj.translation_mm, s.position_m[3] * 1e3, rtol=1e-12)
    assert same_rotation(obj.quaternion_xyzw(), s.orientation_xyzw[3])
    assert len(datagram(s, 3, 77, "quad", pad_to=1024)) == 1024


def test_send_offsets_follow_the_recording_and_the_speed() -> None:
    s = series()
    np.testing.assert_allclose(send_offsets_s(s, 2.0), (s.t_ns - s.t_ns[0]) * 1e-9 / 2.0)


def receive_all(sock: socket.socket) -> list[vicon.ViconPacket]:
    sock.settimeout(0.5)
    packets = []
    try:
        while True:
            packets.append(vicon.decode(sock.recv(65535)))
    except TimeoutError:
        return packets


@pytest.fixture
def receiver() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    yield sock
    sock.close()


def test_replayer_sends_every_pose_in_order(receiver: socket.socket) -> None:
    s = series()
    sent: list[int] = []
    stats = ViconReplayer(s, "127.0.0.1", receiver.getsockname()[1],
                          ReplayConfig(speed=20.0, first_frame=500)).run(
        on_sent=lambda i, _: sent.append(i))
    packets = receive_all(receiver)
    assert stats.sent == len(s) and stats.loops == 1 and sent == list(range(len(s)))
    assert [p.frame_number for p in packets] == list(range(500, 500 + len(s)))
    for p, position in zip(packets, s.position_m, strict=True):
        np.testing.assert_allclose(p.objects[0].position_m, position, rtol=1e-12)


def test_looping_keeps_frame_numbers_increasing(receiver: socket.socket) -> None:
    s = series(5)
    replayer = ViconReplayer(s, "127.0.0.1", receiver.getsockname()[1],
                             ReplayConfig(speed=20.0, loop=True))
    count = [0]

    def on_sent(_index: int, _wall: float) -> None:
        count[0] += 1
        if count[0] == 12:
            replayer.stop.set()

    stats = replayer.run(on_sent=on_sent)
    frames = [p.frame_number for p in receive_all(receiver)]
    assert stats.sent == 12 and stats.loops == 2
    assert frames == list(range(1, 13))


@pytest.mark.parametrize(("kwargs", "match"), [({"speed": 0.0}, "speed"),
                                               ({"first_frame": -1}, "uint32")])
def test_bad_replay_settings(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ReplayConfig(**kwargs)


def test_cli_replays_a_csv_file(tmp_path: Path, receiver: socket.socket,
                                capsys: pytest.CaptureFixture[str]) -> None:
    s = series()
    path = csv_file(tmp_path, s)
    loaded = load_vicon(path)
    np.testing.assert_allclose(loaded.position_m, s.position_m)
    with pytest.raises(SystemExit) as done:
        main(["replay-mocap", str(path), "--port", str(receiver.getsockname()[1]),
              "--speed", "20", "--object", "uav"])
    assert done.value.code == 0
    packets = receive_all(receiver)
    assert len(packets) == len(s)
    assert all(same_rotation(p.objects[0].quaternion_xyzw(), q)
               for p, q in zip(packets, s.orientation_xyzw, strict=True))
    assert f"sent {len(s)} datagrams" in capsys.readouterr().out


@pytest.mark.parametrize(("args", "match"), [
    (["--port", "0"], "not a UDP port"), (["--speed", "-1"], "speed"),
    (["--start", "100"], "at least two poses")])
def test_cli_errors_are_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            args: list[str], match: str) -> None:
    path = csv_file(tmp_path, series())
    with pytest.raises(SystemExit) as done:
        main(["replay-mocap", str(path), *args])
    assert done.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]
