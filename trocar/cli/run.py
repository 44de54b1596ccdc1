"""``trocar run {line,circle,helix,FILE.csv}``: one closed-loop simulation and its metrics."""

from __future__ import annotations

import argparse


def add_run_options(p) -> None:
    """Options shared by ``run`` and the commands that run experiments."""
    p.add_argument("--robot", default="d2m2", help="plant robot: built-in name or file (d2m2)")
    p.add_argument("--controller-robot", help="controller's robot file, if it differs")
    p.add_argument(
        "--law",
        default="decoupling-compensated",
        help="control law, optionally +observer or +dob (see --list-laws)",
    )
    p.add_argument("--kp", type=float, help="tip stiffness K_p [1/s²] (paper: 3000)")
    p.add_argument("--kd", type=float, help="tip damping K_d [1/s] (paper: 25)")
    p.add_argument("--alpha", type=float, help="posture gain α (< 0; paper: -4600)")
    p.add_argument(
        "--friction-compensation", action="store_true", help="add FV q̇ + FS sign(q̇) to the torque"
    )
    p.add_argument(
        "--noise",
        action="store_true",
        help="encoder quantization and noise (the reference scenario)",
    )
    p.add_argument(
        "--filter", type=float, metavar="HZ", help="low-pass the velocity at HZ (implies --noise)"
    )
    p.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    p.add_argument("--plant", choices=("pinocchio", "mujoco"), default="pinocchio")
    p.add_argument("--plant-dt", type=float, default=1e-4, help="plant step [s] (1e-4)")
    p.add_argument(
        "--mass-scale",
        type=float,
        default=1.0,
        help="plant link masses and first moments ÷ the controller's (centres of mass kept; the "
        "inertias about the link origins follow --inertia-scale: give both for a uniformly "
        "heavier body)",
    )
    p.add_argument(
        "--inertia-scale",
        type=float,
        default=1.0,
        help="plant link inertias about their origins ÷ the controller's",
    )
    p.add_argument("--trocar", type=float, nargs=3, metavar=("X", "Y", "Z"), help="trocar [m]")
    p.add_argument("--trocar-motion", choices=("fixed", "breathing", "step"), default="fixed")
    p.add_argument("--no-tau-limit", action="store_true", help="do not saturate torques")
    p.add_argument("--guard", type=float, metavar="MM", help="safe hold when D exceeds MM mm")
    p.add_argument(
        "--duration", type=float, help="stop after this much path time [s] (after any --settle)"
    )
    p.add_argument(
        "--settle",
        type=float,
        default=None,
        metavar="S",
        help="engage the controller S seconds before the path starts; metrics over the path "
        "(default 0, or the law variant's: 1 s for recommended)",
    )
    p.add_argument(
        "--zoh-compensation",
        action="store_true",
        help="evaluate the law at mid-period (cancels the first-order zero-order-hold error)",
    )
    p.add_argument(
        "--observer",
        type=_observer_value,
        nargs="?",
        const="auto",
        metavar="SIGMA_D",
        help="run the law on a model-based Kalman observer (disturbance rate [1/s²/√s]; "
        "default: the observer's tracking-index rule)",
    )


def _observer_value(text: str):
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--observer takes a number or 'auto', got {text!r}"
        ) from None


def register(sub) -> None:
    p = sub.add_parser("run", help="simulate one path in closed loop and print its metrics")
    p.add_argument("path", nargs="?", help="line, circle, helix, or a CSV waypoint file")
    add_run_options(p)
    p.add_argument("--log", metavar="FILE.npz", help="write the log (NPZ)")
    p.add_argument("--csv", metavar="FILE.csv", help="also export the log as CSV")
    p.add_argument("--plot", metavar="FILE", help="one-page figure of the run (PNG/SVG/PDF)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument(
        "--compiled",
        action="store_true",
        help="run on the compiled loop when the configuration has one (the same results to "
        "round-off; trocar compare, sweep and reproduce do this by default)",
    )
    p.add_argument("--list-laws", action="store_true", help="list the control laws and exit")
    p.set_defaults(func=_run)


def config_from_args(args, path: str | None = None):
    """A ``RunConfig`` from the parsed options."""
    from trocar.experiment import RunConfig

    options = {}
    for key in ("kp", "kd", "alpha"):
        value = getattr(args, key)
        if value is not None:
            options[key] = value
    if args.friction_compensation:
        options["friction_compensation"] = True
    noise = "ideal"
    if args.filter is not None:
        noise = "noisy+filter"
    elif args.noise:
        noise = "noisy"
    from trocar.experiment import law_variant

    # NAME, NAME+observer, NAME+dob or recommended (as in trocar compare); options given on the
    # command line win over the variant's
    variant = law_variant(args.law)
    observer = args.observer if args.observer is not None else variant["observer"]
    options = {**variant.get("law_options", {}), **options}
    extra = {
        k: variant[k]
        for k in ("observer_tracking_index", "observer_cutoff_hz")
        if k in variant and observer == variant["observer"]
    }
    if args.settle is not None:
        settle = args.settle
    else:
        settle = variant.get("settle_s", 0.0)
    kwargs = dict(
        robot=args.robot,
        path=path if path is not None else args.path,
        law=variant["law"],
        law_options=options,
        plant=args.plant,
        plant_dt=args.plant_dt,
        noise=noise,
        seed=args.seed,
        mass_scale=args.mass_scale,
        inertia_scale=args.inertia_scale,
        controller_robot=args.controller_robot,
        trocar=tuple(args.trocar) if args.trocar else None,
        trocar_motion=args.trocar_motion,
        tau_limit=not args.no_tau_limit,
        guard_d_limit=None if args.guard is None else args.guard * 1e-3,
        duration=args.duration,
        settle_s=settle,
        observer=observer,
        observer_compensation=variant["observer_compensation"],
        **extra,
        zoh_compensation=args.zoh_compensation,
    )
    if args.filter is not None:
        kwargs["filter_cutoff_hz"] = args.filter
    return RunConfig(**kwargs)


def _run(args) -> int:
    import json

    from trocar.errors import ConfigurationError

    if args.list_laws:
        from trocar.control.registry import law_names

        print("\n".join(law_names()))
        print(
            "(any of them +observer or +dob: on the model-based observer, e.g. hierarchical+observer;"
            " 'recommended': the campaign's best, trocar.experiment.RECOMMENDED)"
        )
        return 0
    if not args.path:
        raise ConfigurationError("run: give a path: line, circle, helix or a CSV waypoint file")
    from trocar.experiment import run_experiment
    from trocar.sim.metrics import format_metrics

    config = config_from_args(args)
    result = run_experiment(config, log_path=args.log, prefer_compiled=args.compiled)
    ran_compiled = bool(result.log.metadata.get("config", {}).get("fast"))
    if args.csv and result.log.n:
        result.log.to_csv(args.csv)
    if args.plot and result.log.n:
        from trocar.report.figures import plot_run

        plot_run(result.log, args.plot)
    if result.metrics is not None:
        if args.json:
            loop = "compiled" if ran_compiled else "python"
            print(
                json.dumps(
                    {"config": config.as_dict(), "loop": loop, "metrics": result.metrics.as_dict()}
                )
            )
        else:
            title = f"{config.path} · {result.log.metadata['law']['name']} · {config.noise} · {config.plant}"
            print(format_metrics(result.metrics, title=title))
            print(
                "loop: compiled (trocar.fast.loop.simulate_fast)"
                if ran_compiled
                else "loop: straightforward Python (trocar.sim.simulate)"
            )
    guard = result.log.metadata.get("guard")
    if guard:
        print(
            f"GUARD TRIPPED at t = {guard['tripped_at_s']:.3f} s: {guard['reason']}; "
            f"safe hold for {guard['holding_ticks']} ticks"
        )
    plant = result.log.metadata.get("plant") or {}
    if isinstance(plant, dict) and plant.get("repaired"):
        what = (plant.get("robot_modifications") or ["inertia repaired"])[-1]
        print(
            f"note: the {plant.get('engine', '')} plant was built from REPAIRED inertial "
            f"parameters ({what}); the controller uses the published ones — "
            f"`trocar robot show {plant.get('robot', '')}` gives the change of A(q)"
        )
    if result.diverged is not None and not result.log_path:
        print("(pass --log FILE.npz to keep the log of a diverged run)")
    if result.log_path:
        print(f"log: {result.log_path}")
    result.raise_if_diverged()
    return 0
