"""The same sweep gives the same table on every executor; an interrupted sweep resumes without
re-running what it stored; a failing run is a row."""

from __future__ import annotations

import pytest

from tests.sweep.conftest import SHORT_S, deterministic, same_rows
from trocar.sweep import LocalExecutor, SerialExecutor, load_sweep, run_sweep

FIFTY = f"""
# 2 laws x 25 Latin-hypercube samples of (alpha, mass mismatch of link 1, noise sigma) = 50 runs
[sweep]
laws = ["decoupling-compensated", "decoupling-literal"]
sampling = "lhs"
samples = 25
seed = 11
[fixed]
noise = "noisy+filter"
duration = {SHORT_S}
[axes.alpha]
low = -20000.0
high = -500.0
scale = "log"
[axes.mass_scale_1]
low = 0.8
high = 1.2
[axes.noise_sigma_scale]
low = 0.5
high = 3.0
"""


@pytest.fixture(scope="module")
def fifty_spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "fifty.toml"
    path.write_text(FIFTY)
    spec = load_sweep(path)
    if spec.n_runs != 50:
        raise AssertionError(f"the test sweep has {spec.n_runs} runs, not 50")
    return spec


@pytest.fixture(scope="module")
def local_table(fifty_spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    with LocalExecutor(2, robot_names=["d2m2"]) as ex:
        outcome = run_sweep(fifty_spec, out, ex, progress=False, figure=False)
    return outcome.table


def test_fifty_runs_local_and_dask_give_identical_tables(fifty_spec, local_table, tmp_path):
    distributed = pytest.importorskip("distributed")
    from trocar.sweep import DaskExecutor

    assert local_table.num_rows == 50
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=False,  # threads: 2-core CI; process workers take ~8 s more to start
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        outcome = run_sweep(
            fifty_spec, tmp_path, DaskExecutor(client=client), progress=False, figure=False
        )
        workers = set(outcome.table.column("worker").to_pylist())  # host:pid:thread
    assert outcome.n_ran == 50
    assert same_rows(deterministic(local_table), deterministic(outcome.table))
    # the runs really were spread: both worker threads did some
    assert len(workers) >= 2

    statuses = set(local_table.column("status").to_pylist())
    d_max = local_table.column("trocar_distance_max_m").to_pylist()
    if statuses != {"ok"} or len(set(d_max)) < 45:
        raise AssertionError(f"the compared runs must be distinct and ok: {statuses}")


class CountingExecutor(SerialExecutor):
    """In-process executor that records the run keys it executed."""

    def __init__(self) -> None:
        self.keys: list[str] = []

    def map_chunks(self, chunks):
        for chunk in chunks:
            self.keys += [t.key for t in chunk]
            yield from super().map_chunks([chunk])


class Interrupted(Exception):
    pass


RESUME = f"""
[sweep]
seed = 3
[fixed]
noise = "noisy"
duration = {SHORT_S}
[axes.alpha]
values = [-1000.0, -4000.0, -16000.0]
[axes.kd]
values = [20.0, 30.0, 40.0]
"""


def test_interrupted_sweep_resumes_without_rerunning(write_spec, tmp_path):
    spec = load_sweep(write_spec(RESUME))
    full = run_sweep(spec, tmp_path / "full", CountingExecutor(), progress=False, figure=False)
    assert full.n_ran == 9

    seen = []

    def interrupt(rows):
        seen.extend(rows)
        if len(seen) >= 4:
            raise Interrupted

    first = CountingExecutor()
    with pytest.raises(Interrupted):
        run_sweep(spec, tmp_path / "cut", first, progress=False, chunk=2, on_rows=interrupt)
    assert len(first.keys) == 4
    assert not (tmp_path / "cut" / "results.parquet").exists()  # not merged yet
    second = CountingExecutor()
    resumed = run_sweep(spec, tmp_path / "cut", second, progress=False, figure=False)
    assert resumed.n_skipped == 4 and resumed.n_ran == 5
    assert not set(first.keys) & set(second.keys)
    assert sorted(first.keys + second.keys) == sorted(r.key for r in spec.runs())
    assert same_rows(deterministic(full.table), deterministic(resumed.table))
    # a third call has nothing to do
    third = CountingExecutor()
    again = run_sweep(spec, tmp_path / "cut", third, progress=False, figure=False)
    assert third.keys == [] and again.n_skipped == 9
    assert again.table.num_rows == 9


def test_failing_runs_are_rows(write_spec, tmp_path):
    spec = load_sweep(
        write_spec(
            f"""
            [sweep]
            laws = ["decoupling-literal"]
            [fixed]
            duration = {SHORT_S}
            tau_limit = false
            [axes.kp]
            values = [3000.0, 1e8]           # 1e8 [1/s²] at 1 kHz: the loop runs away
            [axes.trocar_offset_z]
            values = [0.0, 1.0]              # 1 m up: the path is out of reach
            """
        )
    )
    outcome = run_sweep(spec, tmp_path, SerialExecutor(), progress=False)
    rows = {(r["axis_kp"], r["axis_trocar_offset_z"]): r for r in outcome.table.to_pylist()}
    assert len(rows) == 4 and outcome.n_failed == 3
    ok = rows[(3000.0, 0.0)]
    assert ok["status"] == "ok" and ok["error"] == ""
    diverged = rows[(1e8, 0.0)]
    assert diverged["status"] == "diverged" and "runaway" in diverged["error"]
    assert diverged["n_samples"] < 50  # the partial log's metrics are kept
    for kp in (3000.0, 1e8):
        r = rows[(kp, 1.0)]
        assert r["status"] == "error" and r["error"].startswith("UnreachablePathError")
        assert r["n_samples"] is None
    assert outcome.table_path.is_file() and (tmp_path / "results.csv").is_file()
    assert outcome.figure_path.is_file()
    assert outcome.best.best == 0 and outcome.best.pareto == (0,)
