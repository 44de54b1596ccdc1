"""tools/torque_logs.py: two records compare equal only when every torque is the same bits."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

TOOL = Path(__file__).resolve().parents[1] / "tools" / "torque_logs.py"
_spec = importlib.util.spec_from_file_location("torque_logs", TOOL)
assert _spec is not None and _spec.loader is not None
torque_logs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(torque_logs)


def test_compare_tells_identical_logs_from_ones_one_ulp_apart(tmp_path, capsys):
    tau = np.random.default_rng(0).normal(size=(50, 5))
    np.savez(tmp_path / "a.npz", **{"pinocchio/eq15": tau, "mujoco/eq15": tau})
    np.savez(tmp_path / "b.npz", **{"pinocchio/eq15": tau.copy(), "mujoco/eq15": tau})
    assert torque_logs.compare(str(tmp_path / "a.npz"), str(tmp_path / "b.npz")) == 0
    moved = tau.copy()
    moved[7, 2] = np.nextafter(moved[7, 2], np.inf)
    np.savez(tmp_path / "c.npz", **{"pinocchio/eq15": moved, "mujoco/eq15": tau})
    assert torque_logs.compare(str(tmp_path / "a.npz"), str(tmp_path / "c.npz")) == 1
    assert "pinocchio/eq15: differs" in capsys.readouterr().out
    signed = tau.copy()
    signed[0, 0] = 0.0
    zero = signed.copy()
    zero[0, 0] = -0.0  # equal as numbers, not as bits
    np.savez(tmp_path / "e.npz", **{"pinocchio/eq15": signed, "mujoco/eq15": tau})
    np.savez(tmp_path / "f.npz", **{"pinocchio/eq15": zero, "mujoco/eq15": tau})
    assert torque_logs.compare(str(tmp_path / "e.npz"), str(tmp_path / "f.npz")) == 1
    np.savez(tmp_path / "d.npz", **{"pinocchio/eq15": tau})
    assert torque_logs.compare(str(tmp_path / "a.npz"), str(tmp_path / "d.npz")) == 1
