"""`uav-corridor estimate`, `uav-corridor validate` and `uav-corridor bench vision`."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from uav_corridor.cli.main import main
from uav_corridor.cli.vision_cmd import apply_overrides
from uav_corridor.common.camera_model import CameraModel
from uav_corridor.tools.errors import UsageError
from uav_corridor.util.paths import DataNotFoundError, bags_dir, config_file, require_shared_data
from uav_corridor.vision import EstimatorParams
from uav_corridor.vision.synthetic import render_corridor

KEYS = {"image", "ok", "reason", "detail", "vp_px", "R_c_from_k", "y_r", "z_r", "n_segments", "ms",
        "confidence"}


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    out = capsys.readouterr()
    return int(exit_info.value.code), out.out, out.err


@pytest.fixture
def images(tmp_path: Path) -> list[Path]:
    camera = CameraModel.load(config_file("camera.yaml"))
    paths = []
    for i, y in enumerate((0.0, 0.5)):
        path = tmp_path / f"corridor_{i}.png"
        cv2.imwrite(str(path), render_corridor(camera, y_m=y, z_m=-0.2).image)
        paths.append(path)
    return paths


def test_estimate_json_lines_and_overlay(images: list[Path], tmp_path: Path, capsys) -> None:
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not an image")
    argv = ["estimate", str(images[0]), str(broken), str(images[1]), "--camera",
            str(config_file("camera.yaml")), "--json", "--overlay", str(tmp_path / "ov")]
    code, out, _ = run_cli(argv, capsys)
    rows = [json.loads(line) for line in out.splitlines()]
    assert code == 1                                   # one image could not be read
    assert [Path(r["image"]).name for r in rows] == ["corridor_0.png", "broken.png",
                                                     "corridor_1.png"]
    assert all(set(r) >= KEYS for r in rows)
    assert rows[0]["ok"] and rows[2]["ok"] and not rows[1]["ok"]
    assert "cannot read" in rows[1]["detail"] and rows[1]["reason"] == "unreadable"
    assert rows[0]["y_r"] == pytest.approx(0.0, abs=0.05)
    assert rows[2]["y_r"] == pytest.approx(0.5, abs=0.05)
    assert len(rows[0]["R_c_from_k"]) == 3 and rows[0]["n_segments"] > 10
    assert sorted(p.name for p in (tmp_path / "ov").iterdir()) == [
        "corridor_0_overlay.png", "corridor_1_overlay.png"]


def test_estimate_with_intrinsics_and_parameters(images: list[Path], capsys) -> None:
    code, out, _ = run_cli(["estimate", str(images[1]), "--fx", "200", "--json", "--set",
                            "corridor_width_m=2", "--set", "corridor_height_m=2.5"], capsys)
    row = json.loads(out)
    assert code == 0 and row["ok"]
    assert row["y_m"] == pytest.approx(0.5, abs=0.05)
    code, out, _ = run_cli(["estimate", str(images[1]), "--fx", "200"], capsys)
    assert code == 0 and out.startswith(f"{images[1]}: y_r +0.")


@pytest.mark.parametrize(("argv", "message"), [
    (["estimate", "x.png"], "--camera FILE or --fx"),
    (["estimate"], "image files or --bag"),
    (["estimate", "x.png", "--fx", "200", "--camera", "c.yaml"], "not both"),
    (["estimate", "x.png", "--fx", "200", "--set", "ransac.nope=1"], "unknown parameter"),
    (["estimate", "x.png", "--fx", "200", "--set", "ransac.iterations=0"], "below its minimum"),
    (["estimate", "x.png", "--camera", "/nonexistent/camera.yaml"], "cannot read camera_info"),
    (["validate", "--yud", "/nonexistent/yud"], "cannot read"),
])
def test_user_errors_are_one_line_and_exit_2(argv: list[str], message: str, capsys) -> None:
    code, _out, err = run_cli(argv, capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_wrong_size_image_is_reported_per_image(tmp_path: Path, images, capsys) -> None:
    odd = tmp_path / "square.png"
    cv2.imwrite(str(odd), cv2.resize(cv2.imread(str(images[0])), (200, 200)))
    code, out, _ = run_cli(["estimate", str(odd), str(images[0]), "--camera",
                            str(config_file("camera.yaml")), "--json"], capsys)
    rows = [json.loads(line) for line in out.splitlines()]
    assert code == 1 and "aspect ratio" in rows[0]["detail"] and rows[1]["ok"]


def test_parameter_overrides() -> None:
    p = apply_overrides(EstimatorParams(), ["ransac.iterations=300", "segments.detector=lsd",
                                            "principal_lines.neighbour_rad=0.03",
                                            "corridor_width_m=2"])
    assert p.ransac.iterations == 300 and p.segments.detector == "lsd"
    assert p.principal_lines.neighbour_rad == 0.03 and p.corridor_width_m == 2.0
    for bad, match in (("ransac=3", "group"), ("ransac.iterations=many", "must be a int"),
                       ("segments.nfa_validation=1", "must be a bool"), ("x", "NAME=VALUE")):
        with pytest.raises(UsageError, match=match):
            apply_overrides(EstimatorParams(), [bad])


@pytest.mark.slow
def test_estimate_over_a_bag(capsys) -> None:
    bag = bags_dir() / "corridor_flight.mcap"
    if not bag.exists():
        pytest.skip(f"sample bag {bag} is not there")
    code, out, _ = run_cli(["estimate", "--bag", str(bag), "--json"], capsys)
    rows = [json.loads(line) for line in out.splitlines()]
    assert code == 0 and len(rows) > 100
    assert sum(r["ok"] for r in rows) >= 0.9 * len(rows)


@pytest.mark.realdata
def test_validate_yud(tmp_path: Path, capsys) -> None:
    try:
        yud = require_shared_data("yud-train")
    except DataNotFoundError as exc:
        pytest.skip(str(exc))
    code, out, _ = run_cli(["validate", "--yud", str(yud), "--out", str(tmp_path)], capsys)
    assert code == 0 and "75 directions" in out and "under 3 deg" in out
    table = (tmp_path / "yud.md").read_text()
    assert table.count("| P10") == 25


@pytest.mark.slow
def test_validate_writes_the_report(tmp_path: Path, capsys) -> None:
    code, out, err = run_cli(["validate", "--cases", "3", "--per-point", "1", "--out",
                              str(tmp_path)], capsys)
    assert code == 0 and "nominal envelope" in out and "full envelope" in out
    report = (tmp_path / "validation.md").read_text()
    for sweep in ("y_r", "z_r", "yaw_deg", "pitch_deg", "roll_deg", "noise"):
        assert f"## Sweep: {sweep}" in report
        assert (tmp_path / f"sweep_{sweep}.png").stat().st_size > 5000
    assert "validate: nominal" in err


def test_bench_vision_prints_the_table(capsys) -> None:
    code, out, _ = run_cli(["bench", "vision", "--frames", "4", "--sizes", "96x72",
                            "--source", "synthetic"], capsys)
    lines = out.splitlines()
    assert code == 0
    row = next(line for line in lines if line.startswith("| synthetic | 96x72 | 4 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert len(cells) == len(lines[1].strip("|").split("|"))
    assert float(cells[3]) > 0 and float(cells[5]) > 0       # total and detection medians
    code, _, err = run_cli(["bench", "vision", "--sizes", "big"], capsys)
    assert code == 2 and "--sizes" in err


def test_validate_clutter_writes_the_tables_and_reuses_its_cache(tmp_path: Path,
                                                                   capsys) -> None:
    argv = ["validate", "--clutter", "3", "--sizes", "160x120", "--seeds", "7,8",
            "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "out")]
    code, out, err = run_cli(argv, capsys)
    assert code == 0 and "validate: cluttered seed 8 (held out), 160x120" in err
    assert "| seed 7 (held out) | 160x120 | 3 |" in out and "| confidence |" in out
    report = (tmp_path / "out" / "clutter.md").read_text()
    assert "uav-corridor validate --clutter 3 --sizes 160x120 --seeds 7,8" in report
    assert "## Wrong answers" in report and "## Why frames were not ok" in report
    assert (tmp_path / "out" / "clutter_confidence.png").stat().st_size > 5000
    cached = sorted((tmp_path / "cache").rglob("*.png"))
    assert len(cached) == 6
    stamp = [p.stat().st_mtime_ns for p in cached]
    code, again, _ = run_cli(argv[:-2], capsys)                   # read back, same table
    assert code == 0 and again.splitlines()[2].split("|")[:10] == out.splitlines()[2].split(
        "|")[:10]
    assert [p.stat().st_mtime_ns for p in cached] == stamp
    code, _, err = run_cli(["validate", "--clutter", "2,2", "--sizes", "160x120"], capsys)
    assert code == 2 and "one count" in err


@pytest.mark.slow
def test_validate_pybullet_second_renderer(tmp_path: Path, capsys) -> None:
    code, out, _ = run_cli(["validate", "--pybullet", "3", "--sizes", "320x240", "--out",
                            str(tmp_path)], capsys)
    assert code == 0 and "| PyBullet (seed 1) | 320x240 | 3 |" in out
    assert "rendered by PyBullet" in (tmp_path / "clutter.md").read_text()
