"""10⁵ hostile datagrams through the whole robot side, in-process: session gate, safety chain,
law, torque checks and the compiled plant (``serve`` with a ``FuzzSocket`` in place of UDP).

What must hold: no exception, every torque that reached the plant finite, within ±tau_max and
within the slew limit, the tip never out of the workspace (beyond the tracking error), every
datagram counted once, ``internal`` = 0. And against what a network attacker can send without the
key (garbage, forgeries, replays, other sessions, HELLO floods), the legitimate master stays in
control. (Authenticated in-session commands with absurd in-bounds targets come from the master
itself, a buggy one: those must hold the robot, and do.)
"""

from __future__ import annotations

import numpy as np
import pytest

from trocar.sim.log import load_log
from trocar.teleop.hostile import ATTACKER_KINDS, HOSTILE_KINDS, fuzz_serve

KEY = b"fuzz-test-key-0123456789abcdef"
N_DATAGRAMS = 100_000


def run_fuzz(out, n, kinds, seed):
    from trocar.robot import load_robot

    stats, master, sock = fuzz_serve(KEY, n, out / "fuzz.npz", kinds=kinds, seed=seed)
    return stats, master, sock, load_log(out / "fuzz.npz"), load_robot("d2m2"), out


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory):
    return run_fuzz(tmp_path_factory.mktemp("fuzz"), N_DATAGRAMS, HOSTILE_KINDS, seed=7)


@pytest.fixture(scope="module")
def attacked(tmp_path_factory):
    return run_fuzz(tmp_path_factory.mktemp("attack"), 30_000, ATTACKER_KINDS, seed=11)


def test_every_datagram_is_counted_once_and_nothing_is_internal(fuzzed):
    stats, master, sock, *_ = fuzzed
    assert sock.count == N_DATAGRAMS and stats.packets_received == N_DATAGRAMS
    dropped = sum(stats.dropped.values())
    assert stats.packets_accepted + dropped + stats.sessions["hellos"] == N_DATAGRAMS
    assert stats.dropped["internal"] == 0
    # every hostile kind was tried, and each drop reason it aims at was seen
    assert set(master.sent) >= {"legit", "absurd_values", "clock_jump", "replay", "hello_flood"}
    for reason in (
        "unauthenticated",
        "bad_version",
        "out_of_range",
        "non_finite",
        "malformed",
        "sequence_jump",
        "future",
        "stale",
        "duplicate",
        "unknown_session",
    ):
        assert stats.dropped[reason] > 0, reason


def test_no_torque_beyond_the_limits_and_no_step_beyond_the_slew_limit(fuzzed):
    stats, _, _, log, robot, _ = fuzzed
    tau = log.tau
    assert np.all(np.isfinite(tau))
    tau_max = np.asarray(robot.tau_max)
    assert np.all(np.abs(tau) <= tau_max * (1 + 1e-12))
    steps = np.abs(np.diff(tau, axis=0))
    assert np.all(steps <= 0.05 * tau_max + 1e-9)
    assert np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.x_d))


def test_the_tip_stays_in_the_workspace(fuzzed):
    stats, *_ = fuzzed
    assert stats.workspace is not None
    # the reference is clamped to the workspace; the tip may pass it only by the tracking error
    assert stats.workspace_excursion_max_m < 2e-3


def test_a_buggy_master_only_gets_holds(fuzzed):
    stats, master, *_ = fuzzed
    assert stats.refused_commands > 0  # absurd in-bounds targets: refused, robot held
    assert stats.stopped_by == "fuzz done"


def test_against_an_attacker_the_live_master_keeps_control(attacked):
    stats, master, _, log, _, out = attacked
    side = np.load(out / "fuzz.teleop.npz")
    running = side["state"] == 1
    assert master.welcomes == 1 and stats.sessions["sessions_started"] == 1
    first = int(np.argmax(running))
    assert running[first:].all(), "an attacker's datagram interrupted the live master"
    assert stats.watchdog_trips == 0 and stats.refused_commands == 0
    assert stats.dropped["internal"] == 0
    # the robot followed the master's circle (1 cm radius) while under attack
    assert np.ptp(log.x_d[running], axis=0).max() > 5e-3
    assert np.all(np.abs(log.tau) <= np.asarray(attacked[4].tau_max) * (1 + 1e-12))
