"""The replay page: self-contained, the right frames, FK positions; the CLI. No browser here
(see test_browser.py)."""

from __future__ import annotations

import json
import re

import numpy as np
import pinocchio as pin
import pytest

import trocar
from trocar.cli import main
from trocar.errors import ConfigurationError
from trocar.report import robot_for_log
from trocar.report.replay import QUANTUM_M, frame_indices, replay_data, write_replay_html

from . import synthetic_log


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


@pytest.fixture(scope="module")
def log():
    return synthetic_log(duration_s=1.0)


def _page_data(page: str) -> dict:
    m = re.search(r'<script id="trocar-data" type="application/json">(.*?)</script>', page, re.S)
    if m is None:
        raise AssertionError("no trocar-data block in the page")
    return json.loads(m.group(1))


def test_frame_indices_subsample_to_fps_and_keep_the_last_sample():
    t = np.arange(1001) / 1000.0  # 1 s at 1 kHz
    idx = frame_indices(t, fps=50)
    assert idx.size == 51
    assert np.allclose(np.diff(t[idx]), 0.02)
    assert idx[0] == 0 and idx[-1] == 1000
    # an end that is not a multiple of 1/fps is still shown
    idx = frame_indices(t[: 1011 - 20], fps=50)
    assert idx[-1] == 1011 - 21


@pytest.mark.parametrize("fps", [0.0, -5.0, float("nan")])
def test_frame_indices_refuse_bad_fps(fps):
    with pytest.raises(ConfigurationError, match="fps"):
        frame_indices(np.arange(10) / 1000.0, fps=fps)


def test_page_is_self_contained_and_holds_the_frames(tmp_path, log, robot):
    info = write_replay_html(log, robot, tmp_path / "run.html", fps=50)
    page = info.path.read_text(encoding="utf-8")
    assert info.size_bytes == info.path.stat().st_size
    assert info.frames == 51
    # nothing is fetched: no external script, stylesheet, image or import
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)\s*=", page, re.I)
    assert not re.search(r"\bimport\s*\(|\bimport\s+[\w{*].*\bfrom\s*['\"]", page)
    assert "OrbitControls" in page and "WebGLRenderer" in page
    assert info.size_bytes < 1_000_000  # mailable
    data = _page_data(page)
    assert data["frames"] == info.frames == len(data["t_s"])
    assert data["origins_per_frame"] == robot.model.njoints
    assert len(data["origins"]) == info.frames * robot.model.njoints * 3


def test_frame_positions_are_the_fk_of_the_logged_q(log, robot):
    data = replay_data(log, robot, fps=10)
    k = 4
    i = int(np.searchsorted(log.t, data["t_s"][k] - 1e-9))
    pin_data = robot.new_data()
    pin.framesForwardKinematics(robot.model, pin_data, log.q[i])
    nj = robot.model.njoints
    origins = np.array(data["origins"]).reshape(-1, nj, 3) * QUANTUM_M
    for j in range(nj):
        np.testing.assert_allclose(origins[k, j], pin_data.oMi[j].translation, atol=QUANTUM_M)
    tip = np.array(data["tip"]).reshape(-1, 3) * QUANTUM_M
    np.testing.assert_allclose(tip[k], robot.tip_position(log.q[i]), atol=QUANTUM_M)
    np.testing.assert_allclose(
        np.array(data["x_d"]).reshape(-1, 3)[k] * QUANTUM_M, log.x_d[i], atol=QUANTUM_M
    )
    assert data["e_mm"][k] == pytest.approx(log.e[i] * 1e3, abs=1e-4)
    assert data["D_mm"][k] == pytest.approx(log.D[i] * 1e3, abs=1e-4)


def test_a_diverged_run_is_replayed_up_to_its_last_finite_sample(robot):
    log = synthetic_log(duration_s=0.5)
    log.q[300:] = np.nan
    log.e[200:] = np.nan
    data = replay_data(log, robot, fps=50)
    assert data["t_s"][-1] == pytest.approx(log.t[299])
    assert data["e_mm"][-1] is None  # the page shows '–'


def test_wrong_robot_and_missing_fields_are_refused(tmp_path, log):
    other = trocar.load_robot("d2m2")
    bad = synthetic_log(duration_s=0.1)
    bad.q = bad.q[:, :4]
    with pytest.raises(ConfigurationError, match="nq = 4"):
        replay_data(bad, other)
    with pytest.raises(ConfigurationError, match="'x_d'"):
        replay_data({"t": log.t, "q": log.q, "x": log.x}, other)


def test_robot_comes_from_the_metadata_or_the_override(log):
    assert robot_for_log(log).name == "d2m2"
    assert robot_for_log(log, "d2m2").name == "d2m2"
    orphan = synthetic_log(duration_s=0.1)
    orphan.metadata = {}
    with pytest.raises(ConfigurationError, match="--robot"):
        robot_for_log(orphan)
    moved = synthetic_log(duration_s=0.1)
    moved.metadata = {"robot": {"name": "d2m2", "source": "/nonexistent/d2m2.toml"}}
    assert robot_for_log(moved).name == "d2m2"  # falls back to the built-in name


def test_cli_replay_writes_the_page(tmp_path, capsys):
    path = synthetic_log(duration_s=0.5).save(tmp_path / "run.npz")
    out = tmp_path / "out" / "run.html"
    assert main(["replay", str(path), "--html", str(out), "--fps", "20"]) == 0
    assert out.is_file() and "frames" in capsys.readouterr().out
    assert _page_data(out.read_text(encoding="utf-8"))["frames"] == 11
    assert main(["replay", str(path), "--robot", "no-such-robot"]) == 1
