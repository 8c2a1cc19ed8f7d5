"""jde-plan run as a subprocess: npz contents, exit codes, one-line errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def map_yaml(tmp_path_factory) -> Path:
    """6 × 4 m at 0.05 m: a wall at x = 3 m with a 0.4 m gap (y 1.0–1.4) and a 1 m gap
    (y 2.5–3.5); a closed box around (5, 0.5)."""
    folder = tmp_path_factory.mktemp("map")
    res, h, w = 0.05, 80, 120
    image = np.full((h, w), 254, np.uint8)
    rows, cols = np.mgrid[:h, :w]
    x, y = (cols + 0.5) * res, (h - rows - 0.5) * res  # image row 0 = top
    wall = (x > 3.0) & (x < 3.1) & ~((y > 1.0) & (y < 1.4)) & ~((y > 2.5) & (y < 3.5))
    box = ((np.abs(x - 5.0) < 0.5) & (np.abs(y - 0.6) < 0.45)
           & ~((np.abs(x - 5.0) < 0.4) & (np.abs(y - 0.6) < 0.35)))
    image[wall | box] = 0
    Image.fromarray(image).save(folder / "gap.pgm")
    (folder / "gap.yaml").write_text(
        "image: gap.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return folder / "gap.yaml"


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "operator_tools.plan", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_plan_writes_npz_and_png(map_yaml, tmp_path):
    out, png = tmp_path / "plan.npz", tmp_path / "plan.png"
    result = run(str(map_yaml), "--from", "1", "1.2", "--to", "5", "1.2", "--out", str(out),
                 "--png", str(png), "--robot-radius", "0", "--param", "obstacle_influence=1.0")
    assert result.returncode == 0, result.stderr
    assert "route length" in result.stdout and "ms" in result.stdout
    data = np.load(out)
    assert {"target", "obstacle", "field", "route", "resolution", "origin"} <= set(data.files)
    assert data["target"].shape == data["field"].shape == data["obstacle"].shape == (80, 120)
    assert float(data["resolution"]) == 0.05
    assert tuple(data["origin"]) == (0.0, 0.0)
    route = data["route"]
    assert route.shape[1] == 2
    assert tuple(route[0]) == pytest.approx((1.0, 1.2)) and tuple(route[-1]) == pytest.approx(
        (5.0, 1.2))
    assert np.isinf(data["target"][12, 100])  # inside the closed box
    # the point robot takes the narrow gap: about the straight line
    length = float(result.stdout.split("route length")[1].split("m")[0])
    assert length == pytest.approx(np.hypot(*np.diff(route, axis=0).T).sum(), abs=1e-3)
    assert length < 4.3
    assert png.stat().st_size > 0


def test_robot_radius_closes_the_narrow_gap(map_yaml, tmp_path):
    out = tmp_path / "plan.npz"
    result = run(str(map_yaml), "--from", "1", "1.2", "--to", "5", "1.8", "--out", str(out),
                 "--robot-radius", "0.25")
    assert result.returncode == 0, result.stderr
    route = np.load(out)["route"]
    at_wall = route[np.abs(route[:, 0] - 3.05) < 0.1]
    assert (at_wall[:, 1] > 2.5).all()  # through the wide gap


@pytest.mark.parametrize("args, reason, status", [
    (["--from", "1", "1", "--to", "5", "0.6", "--robot-radius", "0.25"], "unreachable", 1),
    (["--from", "1", "1", "--to", "3.05", "0.5"], "goal_in_obstacle", 1),
    (["--from", "1", "1", "--to", "9", "1"], "goal_outside_map", 1),
    (["--from", "-1", "1", "--to", "2", "1"], "start_outside_map", 1),
    (["--from", "1", "1", "--to", "2", "1", "--robot-radius", "-1"], "robot_radius", 2),
    (["--from", "1", "1", "--to", "2", "1", "--param", "nonsense=1"], "unknown parameter", 2),
    (["--from", "1", "1"], "required", 2),
    (["--from", "1", "x", "--to", "2", "1"], "invalid float", 2),
])
def test_errors_are_one_line_with_non_zero_exit(map_yaml, tmp_path, args, reason, status):
    out = tmp_path / "plan.npz"
    result = run(str(map_yaml), *args, "--out", str(out))
    assert result.returncode == status
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and reason in lines[0]
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_missing_map_and_unwritable_output(map_yaml, tmp_path):
    missing = run(str(tmp_path / "none.yaml"), "--from", "1", "1", "--to", "2", "1",
                  "--out", str(tmp_path / "p.npz"))
    assert missing.returncode == 2 and len(missing.stderr.strip().splitlines()) == 1
    unwritable = run(str(map_yaml), "--from", "1", "1", "--to", "2", "1",
                     "--out", str(tmp_path / "no" / "dir" / "p.npz"))
    assert unwritable.returncode == 2
    assert len(unwritable.stderr.strip().splitlines()) == 1
    assert "cannot write" in unwritable.stderr


def test_help_explains():
    result = run("--help")
    assert result.returncode == 0
    assert "--robot-radius" in result.stdout and "npz" in result.stdout
