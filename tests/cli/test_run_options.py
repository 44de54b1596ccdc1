"""The options of ``trocar run`` and ``trocar serve`` built from the RunConfig declarations give
the configurations the hand-written options gave (written out below field by field), and a bad
value names its flag."""

from __future__ import annotations

import pytest

from trocar.cli import build_parser, main
from trocar.cli.run import config_from_args
from trocar.experiment import RunConfig

RECOMMENDED_OPTIONS = {
    "friction_compensation": True,
    "kp": [2000.0, 2000.0, 2000.0],
    "kd": [50.0, 50.0, 50.0],
    "kp_trocar": [2000.0, 2000.0],
    "kd_trocar": [50.0, 50.0],
}

RUN_LINES = {
    "run line": RunConfig(path="line"),
    "run circle --law hierarchical --noise --observer": RunConfig(
        path="circle", law="hierarchical", noise="noisy", observer="auto"
    ),
    "run helix --law recommended": RunConfig(
        path="helix",
        law="hierarchical",
        law_options=RECOMMENDED_OPTIONS,
        observer="auto",
        observer_compensation=True,
        observer_tracking_index=1.0,
        observer_cutoff_hz=3.0,
        settle_s=1.0,
    ),
    # an explicit flag wins over the variant; another observer drops the variant's tracking index
    "run line --law recommended --settle 0 --kd 30 --observer 0.3": RunConfig(
        path="line",
        law="hierarchical",
        law_options={**RECOMMENDED_OPTIONS, "kd": 30.0},
        observer=0.3,
        observer_compensation=True,
    ),
    "run line --law hierarchical+dob --filter 30 --seed 4 --plant mujoco --plant-dt 5e-4": (
        RunConfig(
            path="line",
            law="hierarchical",
            noise="noisy+filter",
            filter_cutoff_hz=30.0,
            seed=4,
            plant="mujoco",
            plant_dt=5e-4,
            observer="auto",
            observer_compensation=True,
        )
    ),
    "run line --noise --filter 20": RunConfig(noise="noisy+filter", filter_cutoff_hz=20.0),
    "run line --mass-scale 1.2 --inertia-scale 0.9 --trocar 0.6 -0.03 -0.3 --trocar-motion "
    "breathing --no-tau-limit --guard 5 --duration 0.2 --zoh-compensation "
    "--friction-compensation --kp 2000 --alpha -3000 --controller-robot d2m2": RunConfig(
        mass_scale=1.2,
        inertia_scale=0.9,
        trocar=(0.6, -0.03, -0.3),
        trocar_motion="breathing",
        tau_limit=False,
        guard_d_limit=0.005,
        duration=0.2,
        zoh_compensation=True,
        law_options={"friction_compensation": True, "kp": 2000.0, "alpha": -3000.0},
        controller_robot="d2m2",
    ),
    "run line --law decoupling-literal+observer --settle 0.5": RunConfig(
        law="decoupling-literal", observer="auto", settle_s=0.5
    ),
}


@pytest.mark.parametrize("line", sorted(RUN_LINES))
def test_run_options_give_the_same_config_as_before(line):
    args = build_parser().parse_args(line.split())
    config = config_from_args(args)
    assert config.as_dict() == RUN_LINES[line].as_dict()
    for name, value in RUN_LINES[line].as_dict().items():  # the types too (int stays int)
        assert type(getattr(config, name)) is type(value), name


SERVE_LINES = {
    "serve": RunConfig(plant_dt=1e-3, fast=True),
    "serve --plant pinocchio --rate 500 --plant-dt 5e-4": RunConfig(
        plant_dt=5e-4, control_dt=1.0 / 500.0
    ),
    "serve --robot d2m2 --law hierarchical --kp 2000 --kd 30 --alpha -3000 --plant mujoco": (
        RunConfig(
            law="hierarchical",
            law_options={"kp": 2000.0, "kd": 30.0, "alpha": -3000.0},
            plant="mujoco",
            plant_dt=1e-3,
        )
    ),
    "serve --noise --filter 40 --seed 3 --noise-sigma-scale 2": RunConfig(
        noise="noisy+filter",
        filter_cutoff_hz=40.0,
        seed=3,
        noise_sigma_scale=2.0,
        plant_dt=1e-3,
        fast=True,
    ),
}


@pytest.mark.parametrize("line", sorted(SERVE_LINES))
def test_serve_options_give_the_config_it_runs(line):
    from trocar.cli.serve import served_config_from_args

    config = served_config_from_args(build_parser().parse_args(line.split()))
    assert config.as_dict() == SERVE_LINES[line].as_dict()


def test_serve_shows_its_own_defaults_of_the_run_options(capsys):
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert (
        "--plant-dt PLANT_DT plant integration step; must divide the period [s] (default: 0.001)"
        in text
    )
    assert (
        "(default: fast-chain)" in text
        and "--rate RATE control rate [Hz] (default: 1000.0)" in text
    )


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["run", "line", "--duration", "0"], "--duration: duration"),
        (["run", "line", "--filter", "0", "--duration", "0.01"], "--filter: filter_cutoff_hz"),
        (["run", "line", "--settle", "0.0005", "--duration", "0.01"], "--settle: settle_s"),
        (["run", "line", "--guard", "-1", "--duration", "0.01"], "--guard: guard_d_limit"),
        (["run", "line", "--observer-cutoff", "3", "--duration", "0.01"], "--observer-cutoff:"),
        (["serve", "--rate", "0", "--duration", "0.1"], "--rate"),
        (["serve", "--seed", "-1", "--duration", "0.1"], "--seed: seed"),
    ],
)
def test_a_bad_value_names_its_flag(monkeypatch, capsys, argv, flag):
    monkeypatch.setenv("TROCAR_TELEOP_KEY", "options-test-key-0123456789")
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert flag in err and "\n" not in err, err


def test_serve_refuses_what_it_does_not_run(monkeypatch, capsys):
    """A law variant on the observer (or any field ``trocar serve`` does not run) is refused,
    not dropped."""
    monkeypatch.setenv("TROCAR_TELEOP_KEY", "options-test-key-0123456789")
    assert main(["serve", "--law", "hierarchical+observer", "--duration", "0.1"]) == 1
    err = capsys.readouterr().err
    assert "trocar serve does not run observer" in err


def test_serve_runs_the_python_law_on_the_compiled_plant_with_the_noise_asked(tmp_path):
    """The law's implementation is chosen apart from the plant: ``--law-impl python`` on the
    default (compiled) plant runs and reports the Python law; the served sensor is the one asked."""
    from trocar.run_config import served_config
    from trocar.sim.log import load_log
    from trocar.teleop.server import open_socket, serve

    sock = open_socket("127.0.0.1", 0)
    try:
        serve(
            key=b"options-test-key-0123456789",
            config=served_config(noise="noisy", seed=7),
            law_impl="python",
            sock=sock,
            duration_s=0.03,
            rate_mode="sleep",
            log_path=tmp_path / "s.npz",
            announce=None,
        )
    finally:
        sock.close()
    meta = load_log(tmp_path / "s.npz").metadata
    assert meta["law_impl"] == "python"
    assert meta["backend"]["plant"]["class"] == "FastChainPlant"
    sensor = meta["backend"]["sensor"]
    assert sensor["class"] == "Sensor" and sensor["noise"] and sensor["seed"] == 7
