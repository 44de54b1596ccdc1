"""``trocar run {line,circle,helix,FILE.csv}``: one closed-loop simulation and its metrics."""

from __future__ import annotations

import argparse

from trocar.cli.options import HelpFormatter, add_run_options, config_from_args

__all__ = ["add_run_options", "config_from_args", "register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="simulate one path in closed loop and print its metrics",
        formatter_class=HelpFormatter,
    )
    add_run_options(p)  # every RunConfig field with a flag (trocar.run_config), the path first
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


def _run(args: argparse.Namespace) -> int:
    import json

    from trocar.errors import ConfigurationError

    if args.list_laws:
        from trocar.control.registry import law_names

        print("\n".join(law_names()))
        print(
            "(any of them +observer or +dob: on the model-based observer, e.g. hierarchical+observer;"
            " 'recommended': the campaign's best, trocar.experiment.RECOMMENDED;"
            " 'recommended-identified': the same for a controller on an identified model,"
            " RECOMMENDED_IDENTIFIED)"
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
