"""RunConfig declares each field once (unit, check, flag, sweep role): every field reaches
``trocar run`` and the sweep file, or says why it is internal; each kind of bad value is a
``ConfigurationError`` naming the field; the fields added after sweeps were first written stay out
of the run keys."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from trocar.cli import build_parser
from trocar.cli.options import config_from_args
from trocar.errors import ConfigurationError
from trocar.experiment import RunConfig
from trocar.run_schema import declared, default_of
from trocar.sweep import SweepSpecError, load_sweep

D2M2 = str(Path(__file__).parents[1] / "trocar" / "robot" / "data" / "d2m2.toml")

# field: (trocar run arguments, sweep file TOML value, expected value, other [fixed] lines)
EXAMPLES = {
    "robot": (["--robot", D2M2], f"'{D2M2}'", D2M2, ""),
    "path": (["circle"], "'circle'", "circle", ""),
    "law": (["--law", "hierarchical"], "'hierarchical'", "hierarchical", ""),
    "law_options": (["--kp", "2000"], "2000.0", {"kp": 2000.0}, ""),
    "plant": (["--plant", "mujoco"], "'mujoco'", "mujoco", ""),
    "plant_dt": (["--plant-dt", "5e-4"], "5e-4", 5e-4, ""),
    "control_dt": (["--control-dt", "2e-3"], "2e-3", 2e-3, ""),
    "noise": (["--noise"], "'noisy'", "noisy", ""),
    "filter_cutoff_hz": (["--filter", "30"], "30.0", 30.0, ""),
    "seed": (["--seed", "5"], "5", 5, ""),
    "mass_scale": (["--mass-scale", "1.2"], "1.2", 1.2, ""),
    "inertia_scale": (["--inertia-scale", "0.9"], "0.9", 0.9, ""),
    "noise_sigma_scale": (["--noise-sigma-scale", "2"], "2.0", 2.0, ""),
    "controller_robot": (["--controller-robot", D2M2], f"'{D2M2}'", D2M2, ""),
    "model_error_seed": (["--model-error-seed", "3"], "3", 3, ""),
    "trocar": (["--trocar", "0.6", "-0.03", "-0.3"], "[0.6, -0.03, -0.3]", (0.6, -0.03, -0.3), ""),
    "trocar_depth": (["--trocar-depth", "0.01"], "0.01", 0.01, ""),
    "trocar_motion": (["--trocar-motion", "breathing"], "'breathing'", "breathing", ""),
    "tau_limit": (["--no-tau-limit"], "false", False, ""),
    "guard_d_limit": (["--guard", "5"], "0.005", 0.005, ""),
    "observer": (["--observer"], "'auto'", "auto", ""),
    "zoh_compensation": (["--zoh-compensation"], "true", True, ""),
    "observer_compensation": (["--observer-compensation"], "true", True, ""),
    "observer_tracking_index": (
        ["--observer", "auto", "--observer-tracking-index", "2"],
        "2.0",
        2.0,
        "observer = 'auto'",
    ),
    "observer_cutoff_hz": (
        ["--observer-compensation", "--observer-cutoff", "3"],
        "3.0",
        3.0,
        "observer_compensation = true",
    ),
    "settle_s": (["--settle", "0.5"], "0.5", 0.5, ""),
    "duration": (["--duration", "0.2"], "0.2", 0.2, ""),
    "check_reachable": (["--no-reachability-check"], "false", False, ""),
}

PARAMS = declared(RunConfig)


def test_every_field_is_declared_and_reachable_or_internal():
    from dataclasses import fields

    assert set(PARAMS) == {f.name for f in fields(RunConfig)}
    internal = {n for n, p in PARAMS.items() if p.internal}
    assert internal == {"fast"}  # the command picks the loop (--compiled, --straightforward)
    for name in internal:
        assert not PARAMS[name].flags
    # every other field has an example below, run through the command line and the sweep file
    assert set(EXAMPLES) == set(PARAMS) - internal


def _run_config(argv):
    args = build_parser().parse_args(["run", *argv])
    return config_from_args(args)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_each_field_is_set_by_its_flag(name):
    argv, _, expected, _ = EXAMPLES[name]
    config = _run_config(argv)
    assert getattr(config, name) == expected
    others = [n for n in PARAMS if n != name and getattr(config, n) != default_of(RunConfig, n)]
    assert set(others) <= {"noise", "observer", "observer_compensation"}  # what --filter etc. imply


def _sweep_file(tmp_path, name: str, value: str, context: str, form: str) -> Path:
    lines = {"robot": f"robot = {value}", "path": f"paths = [{value}]", "law": f"laws = [{value}]"}
    fixed, axes = context, ""
    if name in lines:
        head = lines[name]
    else:
        head = ""
        key = "kp" if name == "law_options" else name
        if form == "fixed":
            fixed += f"\n{key} = {value}"
        else:
            axes = f"[axes.{key}]\nvalues = [{value}]"
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(f"[sweep]\n{head}\n[fixed]\n{fixed}\n{axes}\n"))
    return path


@pytest.mark.parametrize("form", ["fixed", "axis"])
@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_each_field_is_set_by_the_sweep_file(tmp_path, name, form):
    _, value, expected, context = EXAMPLES[name]
    param = PARAMS[name]
    path = _sweep_file(tmp_path, name, value, context, form)
    if form == "axis" and param.sweep == "fixed":
        with pytest.raises(SweepSpecError, match=rf"\[axes\] {name}: sweep the trocar"):
            load_sweep(path)
        return
    (run,) = load_sweep(path).runs()
    got = getattr(run.config, name)
    if name == "robot":  # the sweep file resolves a robot file to its path
        got = str(Path(got).resolve())
    assert got == expected
    assert type(got) is type(expected)


BAD = {
    "robot": None,
    "law_options": ["kp"],
    "plant": "bullet",
    "plant_dt": 0.0,
    "noise": "loud",
    "seed": -1,
    "mass_scale": (1.0, -1.0),
    "noise_sigma_scale": -1.0,
    "model_error_seed": 1.5,
    "trocar": (0.6, 0.0),
    "trocar_depth": float("nan"),
    "tau_limit": "yes",
    "guard_d_limit": -0.001,
    "observer": 0.0,
    "zoh_compensation": "yes",
    "observer_compensation": 1,
    "observer_tracking_index": -1.0,
    "settle_s": "x",
    "duration": float("inf"),
    "check_reachable": None,
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_each_bad_value_names_its_field(name):
    """Each check of the declarations; `settle_s = "x"` used to raise a TypeError from numpy and
    `zoh_compensation = "yes"` (a string) passed as true."""
    with pytest.raises(ConfigurationError, match=rf"^{name} must be "):
        RunConfig(**{name: BAD[name]})


ORIGINAL_FIELDS = {
    "robot", "path", "law", "law_options", "plant", "plant_dt", "control_dt", "noise",
    "filter_cutoff_hz", "seed", "mass_scale", "inertia_scale", "noise_sigma_scale",
    "controller_robot", "trocar", "trocar_depth", "trocar_motion", "tau_limit", "guard_d_limit",
    "observer", "zoh_compensation", "observer_compensation", "duration", "check_reachable",
    "fast",
}  # fmt: skip
"""The RunConfig fields of the first sweeps: every run key hashes them. A field added since must
be declared ``added_later`` (left out of the key at its default) or every stored key changes."""


def test_fields_added_later_are_declared_so():
    assert {n for n, p in PARAMS.items() if not p.added_later} == ORIGINAL_FIELDS


def test_the_sweep_docs_list_every_parameter():
    text = (Path(__file__).parents[1] / "docs" / "sweeps.md").read_text()
    table = text[text.index("### What can be fixed or swept") : text.index("### Validation")]
    for name, param in PARAMS.items():
        if param.sweep != "sweep":
            assert f"`{name}`" in table, name
