"""A run's command-line options, built from the ``RunConfig`` declarations (``trocar.run_schema``).

``add_run_options(parser, fields)`` adds the flags the fields declare (type, choices, metavar,
unit and default in the help); ``config_from_args(args)`` builds the ``RunConfig``: the command's
defaults, then the law variant of ``--law`` (``NAME+observer``, ``NAME+dob``, ``recommended``),
then every flag given. A flag not given is None in ``args``, so a variant's setting stays unless
the flag overrides it. A bad value is a ``ConfigurationError`` that names the flag.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any, cast

from trocar.run_schema import BOOLEAN, Choice, Flag, Kind, Param

if TYPE_CHECKING:
    from trocar.run_config import RunConfig

__all__ = ["HelpFormatter", "add_run_options", "add_straightforward_flag", "config_from_args"]


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """'(default: X)' after the help of an option with a default. The run options' parser default
    is None ('not given'): their help states RunConfig's default itself."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def add_straightforward_flag(parser: argparse.ArgumentParser) -> None:
    """Add ``--straightforward`` (commands that run many configurations): every configuration on
    the straightforward Python loop instead of the compiled one; ``args.straightforward``."""
    parser.add_argument(
        "--straightforward",
        action="store_true",
        help="run every configuration on the straightforward Python loop (default: the compiled "
        "loop wherever the configuration has one; the same results to round-off)",
    )


def _params() -> dict[str, Param]:
    from trocar.experiment import RunConfig
    from trocar.run_schema import declared

    return declared(RunConfig)


def _dest(name: str, flag: Flag) -> str:
    return f"law_option_{flag.option}" if flag.option else name


def add_run_options(
    parser: argparse.ArgumentParser,
    fields: Iterable[str] | None = None,
    defaults: dict[str, Any] | None = None,
    helps: dict[str, str] | None = None,
) -> None:
    """Add the flags of the ``RunConfig`` fields ``fields`` (None: every field with a flag) to
    ``parser``. ``defaults``: field → the command's default where it differs from RunConfig's
    (shown in the help; ``config_from_args`` starts from it). ``helps``: flag → the command's
    help where it differs from the declared one."""
    from trocar.experiment import RunConfig
    from trocar.run_schema import default_of

    params = _params()
    names = [n for n, p in params.items() if p.flags] if fields is None else list(fields)
    defaults, helps = dict(defaults or {}), dict(helps or {})
    for name in names:
        default = defaults.get(name, default_of(RunConfig, name))
        for flag in params[name].flags:
            flag = flag._replace(help=helps.get(flag.name, flag.help))
            _add_flag(parser, name, params[name], flag, default)
    parser.set_defaults(run_fields=tuple(names), run_defaults=defaults)


def _add_flag(
    parser: argparse.ArgumentParser, name: str, param: Param, flag: Flag, default: Any
) -> None:
    kind = flag.kind or param.kind
    dest = _dest(name, flag)
    text = _help(param, flag, kind, default)
    if not flag.name.startswith("-"):  # a positional argument
        parser.add_argument(dest, nargs=flag.nargs, help=text)
        return
    if kind is BOOLEAN or (flag.const is not None and flag.nargs is None):
        const = (not default) if flag.const is None else flag.const
        parser.add_argument(
            flag.name, dest=dest, action="store_const", const=const, default=None, help=text
        )
        return
    extra = (
        {"choices": kind.options} if isinstance(kind, Choice) else {"type": _text_type(flag, kind)}
    )
    if flag.nargs == "?":
        extra["const"] = flag.const
    metavar = flag.metavar or (flag.option.upper() if flag.option else None)
    parser.add_argument(
        flag.name, dest=dest, default=None, nargs=flag.nargs, metavar=metavar, help=text, **extra
    )


def _help(param: Param, flag: Flag, kind: Kind, default: Any) -> str:
    text = flag.help
    takes_value = kind is not BOOLEAN and (flag.const is None or flag.nargs is not None)
    if takes_value and flag.factor == 1.0 and param.unit not in ("", "-") and not flag.option:
        text += f" [{param.unit}]"
    if not takes_value or flag.option or not flag.name.startswith("-"):
        return text
    if default is None:
        return text + (f" (default: {param.none})" if param.none else "")
    shown = default / flag.factor if flag.factor != 1.0 else default
    return f"{text} (default: {f'{shown:g}' if isinstance(shown, float) else shown})"


def _text_type(flag: Flag, kind: Kind) -> Callable[[str], Any]:
    """The argparse ``type`` of a flag: the kind's reading of the text, an error naming the flag."""

    def parse(text: str) -> Any:
        try:
            return kind.from_text(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{flag.name} takes {kind.requirement}, got {text!r}"
            ) from None

    parse.__name__ = kind.name
    return parse


def config_from_args(
    args: argparse.Namespace, path: str | None = None, **changes: Any
) -> RunConfig:
    """The ``RunConfig`` of the options ``add_run_options`` added: the command's defaults, the
    law variant of ``--law``, the flags given, then ``path`` (when given) and ``changes`` (what
    the command sets itself)."""
    from trocar.errors import ConfigurationError
    from trocar.experiment import RunConfig

    names = args.run_fields
    kwargs = dict(args.run_defaults)
    given = _given(args, names)
    if "law" in given:
        kwargs.update(_variant(given.pop("law"), given))
    kwargs.update(given)
    options = _law_options(args, names)
    if options:
        kwargs["law_options"] = {**kwargs.get("law_options", {}), **options}
    if path is not None:
        kwargs["path"] = path
    kwargs.update(changes)
    try:
        return RunConfig(**kwargs)
    except ConfigurationError as exc:
        raise _naming_the_flag(exc, names) from None


def _given(args: argparse.Namespace, names: Iterable[str]) -> dict[str, Any]:
    """Field → value of every flag given (law options aside); the fields a flag implies last."""
    params = _params()
    given: dict[str, Any] = {}
    implied: dict[str, Any] = {}
    for name in names:
        for flag in params[name].flags:
            value = None if flag.option else getattr(args, _dest(name, flag), None)
            if value is None:
                continue
            if flag.factor != 1.0:
                value = value * flag.factor
            given[name] = tuple(value) if isinstance(value, list) else value
            implied.update(flag.implies)
    return {**given, **implied}


def _law_options(args: argparse.Namespace, names: Iterable[str]) -> dict[str, Any]:
    if "law_options" not in names:
        return {}
    options: dict[str, Any] = {}
    for flag in _params()["law_options"].flags:
        value = getattr(args, _dest("law_options", flag), None)
        if value is not None:
            options[cast(str, flag.option)] = value  # every flag of law_options names its option
    return options


def _variant(spec: str, given: dict[str, Any]) -> dict[str, Any]:
    """The fields of the law variant ``spec``; when ``--observer`` names another observer than
    the variant's, the variant's tuning of its observer (tracking index, cut-off) is dropped."""
    from trocar.experiment import law_variant

    variant = law_variant(spec)
    if "observer" in given and given["observer"] != variant.get("observer"):
        for key in ("observer_tracking_index", "observer_cutoff_hz"):
            variant.pop(key, None)
    return variant


def _naming_the_flag(exc: Exception, names: Iterable[str]) -> Exception:
    """``exc`` with the flag of the field its message starts with in front."""
    from trocar.errors import ConfigurationError

    text = str(exc)
    params = _params()
    for name in names:
        flags = [f.name for f in params[name].flags if not f.option]
        if flags and text.startswith(f"{name} "):
            return ConfigurationError(f"{'/'.join(flags)}: {text}")
    return exc
