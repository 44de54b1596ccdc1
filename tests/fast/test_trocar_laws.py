"""The fast trocar-task laws against their straightforward implementations."""

from __future__ import annotations

import numpy as np
import pytest

from tests.fast.parity import assert_same_torque
from trocar.control.law import Reference
from trocar.errors import TrocarError
from trocar.fast import FastHierarchicalLaw
from trocar.fast.registry import fast_law_names, fast_law_spec

TROCAR_TASK_LAWS = [
    n
    for n in fast_law_names()
    if fast_law_spec(n).kernel.startswith("trocar.fast.kernels.trocar_task:")
]
"""The registered fast laws whose kernel is a trocar-task kernel (they share these options)."""
OPTIONS = [
    {},
    {"friction_compensation": True, "tau_limit": 8.0},
    {"kp": [1000.0, 2000.0, 3000.0], "kd_trocar": [20.0, 40.0], "posture_damping": 3.0},
    {"kp_posture": 5.0, "q_posture": "nominal"},
    {"singularity_damping": 1.0},
]


def test_the_trocar_task_laws_are_registered():
    assert set(TROCAR_TASK_LAWS) == {"hierarchical", "augmented", "damped-posture"}


@pytest.mark.parametrize("name", TROCAR_TASK_LAWS)
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(o) or "default")
def test_same_torque_as_straightforward_law(robot, name, options):
    options = dict(options)
    if options.get("q_posture") == "nominal":
        options["q_posture"] = 0.5 * (robot.q_min + robot.q_max) + 0.1
    if name == "damped-posture":  # it refuses the options it has no use for
        for key in ("kd_trocar", "kp_posture", "q_posture"):
            options.pop(key, None)
        options.setdefault("beta", 80.0)
    saturated = assert_same_torque(name, robot, options)
    if "tau_limit" in options:
        assert saturated > 0


def test_bad_input_raises_the_straightforward_error(d2m2):
    fast = FastHierarchicalLaw(d2m2)
    q = np.array([0.0, 0.8, -1.5, 0.0, 0.0])
    ref = Reference.fixed(d2m2.tip_position(q), d2m2.tip_position(q) + [0, 0, 0.1])
    with pytest.raises(TrocarError, match="qd"):
        fast.compute(q, np.full(5, np.nan), ref)
