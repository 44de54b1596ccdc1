"""The log format: NPZ round trip, CSV export, clear errors on bad files."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from trocar.sim import FIELDS, Log, LogFormatError, load_log


def filled_log(n=7, nq=5, seed=0):
    rng = np.random.default_rng(seed)
    log = Log.allocate(n, nq, {"law": {"name": "x", "kp": 3000.0}, "seed": 4})
    for a in log.arrays().values():
        if a.dtype == bool:
            a[:] = rng.random(a.shape) > 0.5
        elif a.dtype.kind == "i":
            a[:] = rng.integers(0, nq, a.shape)
        else:
            a[:] = rng.standard_normal(a.shape)
    return log


def test_allocate_shapes_and_dtypes():
    log = Log.allocate(11, 5)
    for spec in FIELDS:
        a = getattr(log, spec.name)
        assert a.dtype == np.dtype(spec.dtype), spec.name
        assert a.shape[0] == 11
    assert log.q.shape == (11, 5) and log.x.shape == (11, 3) and log.e.shape == (11,)


def test_npz_round_trip(tmp_path):
    log = filled_log()
    path = log.save(tmp_path / "run.npz")
    back = load_log(path)
    for name, a in log.arrays().items():
        b = getattr(back, name)
        assert b.dtype == a.dtype, name
        np.testing.assert_array_equal(b, a, err_msg=name)
    assert back.metadata["law"] == {"name": "x", "kp": 3000.0}
    assert back.metadata["format"] == "trocar-log" and back.metadata["format_version"] == 1


def test_save_adds_suffix(tmp_path):
    assert filled_log().save(tmp_path / "run").name == "run.npz"


def test_csv_export(tmp_path):
    log = filled_log(n=4)
    path = log.to_csv(tmp_path / "run.csv")
    with open(path) as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert len(body) == 4
    assert header[0] == "t"
    assert "q_1" in header and "q_5" in header and "x_z" in header and "compute_time_s" in header
    col = {name: i for i, name in enumerate(header)}
    assert float(body[2][col["q_3"]]) == log.q[2, 2]  # repr round-trips floats exactly
    assert float(body[3][col["p_tr_y"]]) == log.p_tr[3, 1]
    assert float(body[1][col["n_saturated"]]) == log.n_saturated[1]
    meta = json.loads((tmp_path / "run.csv.meta.json").read_text())
    assert meta["seed"] == 4


def test_missing_file(tmp_path):
    with pytest.raises(LogFormatError, match="no such log file"):
        load_log(tmp_path / "nope.npz")


def test_not_an_npz(tmp_path):
    p = tmp_path / "bad.npz"
    p.write_text("hello")
    with pytest.raises(LogFormatError, match="bad.npz"):
        load_log(p)


def test_missing_field_is_named(tmp_path):
    log = filled_log()
    arrays = log.arrays()
    del arrays["p_tr"]
    meta = {"format": "trocar-log", "format_version": 1}
    p = tmp_path / "partial.npz"
    np.savez(p, metadata=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(LogFormatError, match=r"partial\.npz.*'p_tr'"):
        load_log(p)


def test_missing_metadata_and_wrong_format(tmp_path):
    p = tmp_path / "nometa.npz"
    np.savez(p, **filled_log().arrays())
    with pytest.raises(LogFormatError, match="metadata"):
        load_log(p)
    p2 = tmp_path / "other.npz"
    np.savez(p2, metadata=np.array(json.dumps({"format": "else"})), **filled_log().arrays())
    with pytest.raises(LogFormatError, match="format"):
        load_log(p2)


def test_bad_shape_is_named(tmp_path):
    arrays = filled_log().arrays()
    arrays["x"] = arrays["x"][:, :2]
    p = tmp_path / "shape.npz"
    np.savez(p, metadata=np.array(json.dumps({"format": "trocar-log"})), **arrays)
    with pytest.raises(LogFormatError, match="'x'.*shape"):
        load_log(p)


def test_doc_lists_every_field_with_its_unit():
    from pathlib import Path

    doc = (Path(__file__).parents[2] / "docs" / "log_format.md").read_text()
    for spec in FIELDS:
        row = f"| `{spec.name}` | {' × '.join(spec.shape)} | {spec.dtype} | {spec.unit} |"
        assert row in doc, f"docs/log_format.md lacks or misdescribes field {spec.name!r}"
