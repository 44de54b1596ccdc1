"""Sweep files: every bad-spec error names the file, the table and the key; expansion is fixed
by the file alone (counts, grid values, samples, derived seeds, keys)."""

from __future__ import annotations

import numpy as np
import pytest

from trocar.sweep import SweepSpecError, load_sweep

GOOD = """
[sweep]
laws = ["decoupling-compensated"]
[fixed]
duration = 0.05
[axes.alpha]
values = [-1000, -4000]
"""

# (file text, table in the message, key in the message)
BAD = {
    "unknown top-level table": ("[sweep]\n[axis.alpha]\nvalues=[1]\n", "[top level]", "axis"),
    "no [sweep]": ("[fixed]\nduration = 0.1\n", "[sweep]", "missing table"),
    "unknown [sweep] key": ("[sweep]\nlaw = 'x'\n", "[sweep]", "law"),
    "unknown law": ("[sweep]\nlaws = ['decoupling-compensatd']\n", "[sweep]", "laws"),
    "empty law list": ("[sweep]\nlaws = []\n", "[sweep]", "laws"),
    "unknown path": ("[sweep]\npaths = ['spiral']\n", "[sweep]", "paths"),
    "unknown robot": ("[sweep]\nrobot = 'nobot'\n", "[sweep]", "robot"),
    "bad sampling": ("[sweep]\nsampling = 'sobol'\n", "[sweep]", "sampling"),
    "samples with grid": ("[sweep]\nsamples = 4\n", "[sweep]", "samples"),
    "zero replicates": ("[sweep]\nreplicates = 0\n", "[sweep]", "replicates"),
    "negative seed": ("[sweep]\nseed = -1\n", "[sweep]", "seed"),
    "lhs without range": (
        "[sweep]\nsampling = 'lhs'\nsamples = 3\n[axes.alpha]\nvalues = [-1.0]\n",
        "[sweep]",
        "sampling",
    ),
    "empty axes": ("[sweep]\n[axes]\n", "[axes]", "empty"),
    "unknown axis key": ("[sweep]\n[axes.alpha]\nvalue = [-1.0]\n", "[axes.alpha]", "value"),
    "empty values": ("[sweep]\n[axes.alpha]\nvalues = []\n", "[axes.alpha]", "values"),
    "duplicate values": ("[sweep]\n[axes.alpha]\nvalues = [-1, -1]\n", "[axes.alpha]", "values"),
    "two forms": (
        "[sweep]\n[axes.alpha]\nvalues = [-1.0]\nlow = -2.0\nhigh = -1.0\n",
        "[axes.alpha]",
        "exactly one",
    ),
    "range with grid": (
        "[sweep]\n[axes.alpha]\nlow = -2.0\nhigh = -1.0\n",
        "[axes.alpha]",
        "low",
    ),
    "inverted range": (
        "[sweep]\nsampling = 'random'\nsamples = 2\n[axes.kp]\nlow = 5.0\nhigh = 1.0\n",
        "[axes.kp]",
        "high",
    ),
    "log across zero": (
        "[sweep]\n[axes.alpha]\nstart = -10.0\nstop = 10.0\nnum = 3\nscale = 'log'\n",
        "[axes.alpha]",
        "scale",
    ),
    "num zero": (
        "[sweep]\n[axes.alpha]\nstart = -1.0\nstop = -2.0\nnum = 0\n",
        "[axes.alpha]",
        "num",
    ),
    "bad scale": (
        "[sweep]\n[axes.alpha]\nstart = -1.0\nstop = -2.0\nnum = 2\nscale = 'exp'\n",
        "[axes.alpha]",
        "scale",
    ),
    "negative mass scale": (
        "[sweep]\n[axes.mass_scale_2]\nvalues = [1.0, -0.5]\n",
        "[axes.mass_scale_2]",
        "values",
    ),
    "link beyond the robot": (
        "[sweep]\n[axes.inertia_scale_9]\nvalues = [1.1]\n",
        "[axes]",
        "inertia_scale_9",
    ),
    "bad noise condition": ("[sweep]\n[axes.noise]\nvalues = ['loud']\n", "[axes.noise]", "values"),
    "negative sigma": (
        "[sweep]\n[axes.noise_sigma_scale]\nvalues = [-1.0]\n",
        "[axes.noise_sigma_scale]",
        "values",
    ),
    "zero filter cut-off": (
        "[sweep]\n[fixed]\nfilter_cutoff_hz = 0\n",
        "[fixed]",
        "filter_cutoff_hz",
    ),
    "law axis": ("[sweep]\n[axes.law]\nvalues = ['augmented']\n", "[axes]", "law"),
    "fixed and swept": (
        "[sweep]\n[fixed]\nkp = 3000.0\n[axes.kp]\nvalues = [1000.0]\n",
        "[axes]",
        "kp",
    ),
    "unknown law option (a typo)": ("[sweep]\n[fixed]\nnosie = 'noisy'\n", "[fixed]", "nosie"),
    "law refuses a value": ("[sweep]\n[axes.kd]\nvalues = [25.0, -1.0]\n", "[axes.kd]", "kd"),
    "plant step not dividing": ("[sweep]\n[fixed]\nplant_dt = 3e-4\n", "[fixed]", "plant_dt"),
    "report axis unknown": ("[sweep]\n[report]\nx = 'beta'\n", "[report]", "x"),
    "bad tracking bound": (
        "[sweep]\n[report]\ntracking_bound_mm = 0\n",
        "[report]",
        "tracking_bound_mm",
    ),
    "per-link factor in fixed": (
        "[sweep]\n[fixed]\nmass_scale_1 = 1.2\n",
        "[fixed]",
        "mass_scale_1",
    ),
    "wrong per-link count": (
        "[sweep]\n[fixed]\nmass_scale = [1.0, 1.1]\n",
        "[fixed]",
        "mass_scale",
    ),
    "not TOML": ("[sweep\n", "not valid TOML", ""),
    # fields the sweep file used to pass on unchecked: a TypeError from numpy, a string as true
    "settle not a number": ("[sweep]\n[fixed]\nsettle_s = 'x'\n", "[fixed]", "settle_s"),
    "switch not a boolean": (
        "[sweep]\n[fixed]\nzoh_compensation = 'yes'\n",
        "[fixed]",
        "zoh_compensation",
    ),
    "observer a table": ("[sweep]\n[fixed]\nobserver = {a = 1}\n", "[fixed]", "observer"),
    "trocar as an axis": ("[sweep]\n[axes.trocar]\nvalues = [1.0]\n", "[axes]", "trocar_offset"),
    "seed sampled": (
        "[sweep]\nsampling = 'lhs'\nsamples = 2\n[axes.seed]\nlow = 0\nhigh = 9\n",
        "[axes.seed]",
        "cannot be sampled",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_names_file_table_and_key(write_spec, case):
    text, table, key = BAD[case]
    path = write_spec(text, name="bad_sweep.toml")
    with pytest.raises(SweepSpecError) as info:
        load_sweep(path)
    message = str(info.value)
    assert str(path) in message, message
    assert table in message, message
    assert key in message, message


def test_missing_file_is_a_spec_error(tmp_path):
    with pytest.raises(SweepSpecError, match="cannot read"):
        load_sweep(tmp_path / "nope.toml")


def test_grid_expansion_counts_values_and_order(write_spec):
    spec = load_sweep(
        write_spec(
            """
            [sweep]
            laws = ["decoupling-compensated", "decoupling-literal"]
            replicates = 2
            [axes.alpha]
            start = -500
            stop = -20000
            num = 4
            scale = "log"
            [axes.noise]
            values = ["ideal", "noisy"]
            """
        )
    )
    runs = spec.runs()
    assert spec.n_runs == len(runs) == 2 * 4 * 2 * 2
    alphas = sorted({r.config.law_options["alpha"] for r in runs})
    np.testing.assert_allclose(alphas, np.geomspace(-20000, -500, 4), rtol=1e-12)
    assert [r.index for r in runs] == list(range(len(runs)))
    assert runs[0].config.law == "decoupling-compensated"
    assert runs[-1].config.law == "decoupling-literal"
    assert len({r.key for r in runs}) == len(runs)


def test_lhs_samples_one_per_stratum_and_seeded(write_spec):
    text = """
    [sweep]
    sampling = "lhs"
    samples = 16
    seed = {seed}
    [axes.kp]
    low = 1000.0
    high = 5000.0
    [axes.alpha]
    low = -20000.0
    high = -500.0
    scale = "log"
    """
    spec = load_sweep(write_spec(text.format(seed=7)))
    pts = spec.sample_points()
    strata = np.floor((pts[:, 0] - 1000.0) / 4000.0 * 16).astype(int)
    assert sorted(strata) == list(range(16))
    assert np.all((pts[:, 1] <= -500.0) & (pts[:, 1] >= -20000.0))
    again = load_sweep(write_spec(text.format(seed=7), name="b.toml")).sample_points()
    other = load_sweep(write_spec(text.format(seed=8), name="c.toml")).sample_points()
    np.testing.assert_array_equal(pts, again)
    assert not np.allclose(pts, other)


def test_derived_seeds_depend_on_parameters_not_order(write_spec):
    a = load_sweep(
        write_spec("[sweep]\nseed = 5\n[axes.alpha]\nvalues = [-1000.0, -2000.0, -3000.0]\n")
    )
    b = load_sweep(
        write_spec("[sweep]\nseed = 5\n[axes.alpha]\nvalues = [-3000.0, -1000.0]\n", "b.toml")
    )
    seeds_a = {r.config.law_options["alpha"]: (r.config.seed, r.key) for r in a.runs()}
    seeds_b = {r.config.law_options["alpha"]: (r.config.seed, r.key) for r in b.runs()}
    assert seeds_a[-1000.0] == seeds_b[-1000.0]
    assert seeds_a[-3000.0] == seeds_b[-3000.0]
    assert len({s for s, _ in seeds_a.values()}) == 3


def test_mismatch_offsets_and_depth_reach_the_run_config(write_spec):
    spec = load_sweep(
        write_spec(
            """
            [sweep]
            [fixed]
            mass_scale = 1.1
            [axes.mass_scale_3]
            values = [2.0]
            [axes.trocar_offset_z]
            values = [0.01]
            [axes.trocar_depth]
            values = [0.02]
            [axes.noise_sigma_scale]
            values = [3.0]
            """
        )
    )
    (run,) = spec.runs()
    c = run.config
    assert c.mass_scale == pytest.approx((1.1, 1.1, 2.2, 1.1, 1.1))
    assert c.inertia_scale == 1.0
    assert c.trocar[2] == pytest.approx(spec.p_tr[2] + 0.01)
    assert c.trocar_depth == 0.02
    assert c.noise_sigma_scale == 3.0


def test_example_sweep_files_are_valid():
    from pathlib import Path

    examples = Path(__file__).parents[2] / "examples"
    counts = {p.name: load_sweep(p).n_runs for p in sorted(examples.glob("sweep_*.toml"))}
    assert counts == {
        "sweep_alpha.toml": 16,
        "sweep_campaign.toml": 2160,
        "sweep_robustness.toml": 192,
    }


# Keys and derived seeds of the example files as stored results hold them (computed before the
# sweep parameters were derived from the RunConfig declarations): they must never change while a
# file's settings stay. sweep_campaign.toml's were taken again when its settings followed the
# retuned RECOMMENDED (test_the_campaign_example_runs_the_recommended_settings).
STORED_KEYS = {
    "sweep_alpha.toml": ("e9b4d38d54e57256", "8ccc1ac8c2c7e99a", 3859855026, 4076654496),
    "sweep_campaign.toml": ("dc51d5830ba73d36", "39f6dabe947ac8ae", 100, 119),
    "sweep_robustness.toml": ("17d25d7f676f79bf", "49192624925b66e6", 2718559608, 2979563979),
}


def test_the_campaign_example_runs_the_recommended_settings():
    """examples/sweep_campaign.toml copies RECOMMENDED (a sweep file cannot name it): every run
    has its law, options and run settings."""
    from pathlib import Path

    from trocar.experiment import RECOMMENDED, law_variant

    spec = load_sweep(Path(__file__).parents[2] / "examples" / "sweep_campaign.toml")
    recommended = law_variant("recommended")
    for run in spec.runs()[::97]:
        c = run.config
        assert c.law == RECOMMENDED["law"] and c.law_options == recommended["law_options"]
        assert {k: getattr(c, k) for k in RECOMMENDED["config"]} == RECOMMENDED["config"]


@pytest.mark.parametrize("name", sorted(STORED_KEYS))
def test_example_files_keep_their_run_keys_and_seeds(name):
    from pathlib import Path

    runs = load_sweep(Path(__file__).parents[2] / "examples" / name).runs()
    first, last = runs[0], runs[-1]
    assert (first.key, last.key, first.config.seed, last.config.seed) == STORED_KEYS[name]


def test_fields_added_later_stay_out_of_the_key_at_their_default():
    from dataclasses import replace

    from trocar.experiment import RunConfig
    from trocar.sweep.keys import derive_seed, run_key

    base = RunConfig()
    assert run_key(base) == "0d9084f3b6f09a77" and derive_seed(7, base, 2) == 788779233
    tuned = replace(base, observer="auto", observer_compensation=True, settle_s=1.0)
    assert run_key(replace(tuned, observer_tracking_index=3.0, model_error_seed=4)) == (
        "97a5442d2667b1cd"
    )
    assert run_key(replace(base, settle_s=0.5)) != run_key(base)


def test_a_settle_given_as_an_integer_keeps_its_key(write_spec):
    """settle_s goes to the run as the file wrote it (1, not 1.0), as sweeps always did."""
    spec = load_sweep(write_spec("[sweep]\n[fixed]\nsettle_s = 1\nduration = 0.05\n"))
    (run,) = spec.runs()
    assert run.config.settle_s == 1 and type(run.config.settle_s) is int
    assert run.key == "47b24193c048126e"
