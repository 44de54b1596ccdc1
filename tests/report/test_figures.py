"""Figures: written, non-empty, the expected axes and labels (with units), format by suffix."""

from __future__ import annotations

import numpy as np
import pytest

import trocar
from trocar.cli import main
from trocar.errors import ConfigurationError
from trocar.report import figures as F

from . import synthetic_log

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def log():
    return synthetic_log(duration_s=0.4, rate_hz=500.0)


@pytest.fixture(scope="module")
def robot():
    return trocar.load_robot("d2m2")


def _labels(fig):
    out = []
    for ax in fig.axes:
        out.append(ax.get_xlabel())
        out.append(ax.get_ylabel())
        if hasattr(ax, "get_zlabel"):
            out.append(ax.get_zlabel())
    return out


def _hlines(ax) -> set[float]:
    """y of the horizontal reference lines of an axes."""
    ys = set()
    for line in ax.get_lines():
        x, y = line.get_xdata(), line.get_ydata()
        if len(y) == 2 and y[0] == y[1] and tuple(x) == (0, 1):
            ys.add(float(y[0]))
    return ys


def _is_png(path) -> bool:
    return path.read_bytes()[:8] == PNG_MAGIC and path.stat().st_size > 5000


def test_no_pyplot_state_is_touched(tmp_path, log):
    import sys

    had_pyplot = "matplotlib.pyplot" in sys.modules
    figures_before = sys.modules["matplotlib.pyplot"].get_fignums() if had_pyplot else None
    F.plot_tracking_and_distance(log, tmp_path / "a.png")
    if had_pyplot:  # imported by another test: our figure must not be registered with it
        assert sys.modules["matplotlib.pyplot"].get_fignums() == figures_before
    else:
        assert "matplotlib.pyplot" not in sys.modules


def test_tracking_and_distance_has_the_papers_bounds_in_mm(tmp_path, log):
    other = synthetic_log(duration_s=0.4, rate_hz=500.0, seed=1)
    out = F.plot_tracking_and_distance([log, other], tmp_path / "fig7", labels=["a", "b"])
    assert out.path.suffix == ".png" and _is_png(out.path)
    ax_e, ax_d = out.figure.axes
    assert ax_e.get_xlabel() == "time t [s]" and "[mm]" in ax_e.get_ylabel()
    assert "trocar distance D [mm]" == ax_d.get_ylabel()
    assert _hlines(ax_e) == {20.0, 1.0}  # real robot < 2 cm, simulation < 1 mm
    assert _hlines(ax_d) == {20.0}
    legend = [t.get_text() for t in ax_e.get_legend().get_texts()]
    assert legend[:2] == ["a", "b"] and any("2 cm" in s for s in legend)
    # data in mm: the drawn tracking error is the log's times 1000
    np.testing.assert_allclose(ax_e.get_lines()[0].get_ydata(), log.e * 1e3)
    lin = F.tracking_and_distance_figure(log, yscale="linear")
    assert lin.axes[0].get_yscale() == "linear"
    with pytest.raises(ConfigurationError, match="labels"):
        F.tracking_and_distance_figure([log, other], labels=["only one"])
    with pytest.raises(ConfigurationError, match="yscale"):
        F.tracking_and_distance_figure(log, yscale="symlog")


def test_torques_one_panel_per_joint_with_units_and_limits(tmp_path, log, robot):
    out = F.plot_torques(log, tmp_path / "fig8.png", robot=robot)
    assert _is_png(out.path)
    axes = out.figure.axes
    assert len(axes) == robot.nq
    assert axes[0].get_ylabel() == "q1 [N]"  # prismatic
    assert all(ax.get_ylabel().endswith("[N·m]") for ax in axes[1:])
    assert axes[-1].get_xlabel() == "time t [s]"
    for ax, limit in zip(axes, robot.tau_max, strict=True):
        assert _hlines(ax) == {float(limit), -float(limit)}
        assert ax.get_legend() is not None
    # without a robot the one in the log's metadata is used
    assert F.torques_figure(log).axes[0].get_ylabel() == "q1 [N]"


def test_path_3d_desired_real_and_trocar(tmp_path, log):
    out = F.plot_path_3d(log, tmp_path / "fig12.svg")
    text = out.path.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text
    (ax,) = out.figure.axes
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x [mm]", "y [mm]", "z [mm]")
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"desired tip path", "real tip path", "trocar point"} <= set(legend)


def test_alpha_sweep_log_axes_both_readings(tmp_path, robot):
    rows = [
        {
            "alpha": -a,
            "reading": reading,
            "trocar_distance_max_m": k / a,
            "tracking_error_max_m": 1e-6,
            "torque_increment_rms": [a * 1e-4 * (j + 1) for j in range(5)],
        }
        for a in (500.0, 4600.0, 20000.0)
        for reading, k in (("decoupling-literal", 2.0), ("decoupling-compensated", 1.0))
    ]
    out = F.plot_alpha_sweep(rows, tmp_path / "sweep.pdf", robot=robot)
    assert out.path.read_bytes()[:5] == b"%PDF-"
    ax_d, ax_e, ax_t = out.figure.axes
    for ax in (ax_d, ax_e, ax_t):
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        assert "|α|" in ax.get_xlabel()
    assert "[mm]" in ax_d.get_ylabel() and "[mm]" in ax_e.get_ylabel()
    assert "N·m" in ax_t.get_ylabel()
    assert {t.get_text() for t in ax_d.get_legend().get_texts()} == {
        "decoupling-literal",
        "decoupling-compensated",
    }
    np.testing.assert_allclose(ax_d.get_lines()[0].get_xdata(), [500.0, 4600.0, 20000.0])
    with pytest.raises(ConfigurationError, match="tracking_error_max_m"):
        F.alpha_sweep_figure([{"alpha": -1.0, "reading": "x", "trocar_distance_max_m": 1.0}])
    with pytest.raises(ConfigurationError, match="no rows"):
        F.alpha_sweep_figure([])


def test_run_page_and_format_by_suffix(tmp_path, log, robot):
    out = F.plot_run(log, tmp_path / "run.pdf", robot=robot)
    assert out.path.read_bytes()[:5] == b"%PDF-"
    labels = _labels(out.figure)
    for expected in (
        "tracking error ‖x − x_d‖ [mm]",
        "trocar distance D [mm]",
        "joint force/torque [N]",
        "joint force/torque [N·m]",
        "z [mm]",
    ):
        assert expected in labels
    assert all(label for ax in out.figure.axes for label in (ax.get_xlabel(), ax.get_ylabel()))
    with pytest.raises(ConfigurationError, match=r"\.jpg"):
        F.plot_run(log, tmp_path / "run.jpg", robot=robot)


def test_cli_plot(tmp_path, capsys):
    path = synthetic_log(duration_s=0.3, rate_hz=500.0).save(tmp_path / "run.npz")
    assert main(["plot", str(path), "--out", str(tmp_path / "page")]) == 0
    assert _is_png(tmp_path / "page.png")  # PNG when the name has no suffix
    assert capsys.readouterr().out.strip().endswith("page.png")
    assert main(["plot", str(tmp_path / "missing.npz")]) == 1
