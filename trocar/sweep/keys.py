"""Stable identities of sweep runs: ``run_key`` (resume looks it up) and ``derive_seed``.

Both hash the canonical JSON of a run's ``RunConfig``. Fields declared ``added_later``
(``trocar.run_schema.Param``) are left out while at their default, so the keys and seeds of sweep
files written before those fields existed do not change.
"""

from __future__ import annotations

import hashlib
import json
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from trocar.run_config import RunConfig

__all__ = ["derive_seed", "run_key"]


def _canonical(obj: object) -> Any:
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, list | tuple):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and obj.is_integer() and abs(obj) < 2**53:
        return float(obj)
    return obj


@cache
def _added_later() -> tuple[tuple[str, object], ...]:
    """(name, default) of the RunConfig fields added after sweeps were first written."""
    from trocar.experiment import RunConfig
    from trocar.run_schema import declared, default_of

    return tuple(
        (name, default_of(RunConfig, name))
        for name, param in declared(RunConfig).items()
        if param.added_later
    )


def _config_dict(config: RunConfig) -> dict[str, Any]:
    d = config.as_dict()
    for name, default in _added_later():
        if name in d and d[name] == default:
            del d[name]
    return d


def run_key(config: RunConfig) -> str:
    """16 hex digits of SHA-256 of the canonical JSON of ``config.as_dict()``: the same
    parameters give the same key on every machine and in every order."""
    text = json.dumps(_canonical(_config_dict(config)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def derive_seed(sweep_seed: int, config: RunConfig, replicate: int) -> int:
    """The noise seed of a run: a hash of the sweep seed, the run's parameters (its seed left out)
    and its replicate number, in [0, 2³²). Never depends on the order runs execute in."""
    d = _config_dict(config)
    d.pop("seed", None)
    text = json.dumps(
        [int(sweep_seed), _canonical(d), int(replicate)], sort_keys=True, separators=(",", ":")
    )
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")
