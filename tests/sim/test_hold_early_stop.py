"""The hold test's early stop and the shared closing, on the cylinder: a held direction stops
once the object rests in the hand with the verdict of the whole second, a slipping one is
still lost, the lift from a kept closed state is the lift of `execute`, and bad settings."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest

from grasp_rl.objects import load_object
from grasp_rl.sim.executor import GraspExecutor, pose_from_rpy
from grasp_rl.sim.hold import FULL_HOLD, HoldSettings, hold_closed, hold_test
from grasp_rl.verify.verifier import DIRECTIONS

# The side power grasp of tests/sim/test_executor.py: palm 9 cm from the axis, facing it.
POWER_GRASP = pose_from_rpy([-0.09, 0.0, 0.06], [0.0, math.pi / 2, 0.0])


@pytest.fixture(scope="module")
def executor() -> GraspExecutor:
    return GraspExecutor(load_object("cylinder"))


def test_a_held_grasp_stops_at_rest_with_the_verdict_of_the_whole_second(executor):
    fast = hold_test(executor, POWER_GRASP, 0.0, DIRECTIONS)
    full = hold_test(executor, POWER_GRASP, 0.0, DIRECTIONS, FULL_HOLD)
    assert full.held.all() and np.array_equal(fast.held, full.held)
    assert full.steps == 6 * FULL_HOLD.steps
    assert fast.steps < full.steps / 2
    assert np.all(fast.displacement <= full.displacement)
    # Bit for bit the same run up to the stop: a stop at the full length changes nothing.
    long_window = HoldSettings(rest_steps=FULL_HOLD.steps)
    same = hold_test(executor, POWER_GRASP, 0.0, DIRECTIONS, long_window)
    assert same.steps == full.steps and np.array_equal(same.displacement, full.displacement)


def test_a_slipping_cylinder_is_still_lost_along_its_axis():
    # Ten times less friction and six times the weight: the wrap holds it sideways, not along z.
    ex = GraspExecutor(load_object("cylinder", friction=0.1, mass=2.0))
    fast = hold_test(ex, POWER_GRASP, 0.0, DIRECTIONS)
    full = hold_test(ex, POWER_GRASP, 0.0, DIRECTIONS, FULL_HOLD)
    assert full.held.tolist() == [True, True, True, True, False, False]
    assert np.array_equal(fast.held, full.held)
    assert np.array_equal(fast.displacement[4:], full.displacement[4:])  # lost: same checks


def test_a_recorder_sees_the_stopped_hold_and_changes_nothing(executor):
    frames: list[str] = []
    plain = hold_test(executor, POWER_GRASP, 0.0, DIRECTIONS[:1])
    executor.recorder = lambda phase, data: frames.append(phase)
    try:
        recorded = hold_test(executor, POWER_GRASP, 0.0, DIRECTIONS[:1])
    finally:
        executor.recorder = None
    assert np.array_equal(recorded.displacement, plain.displacement)
    assert recorded.steps == plain.steps
    chunks = plain.steps // HoldSettings().chunk_steps
    assert frames.count("hold 0") == 1 + chunks  # the start, then every check


def test_the_lift_from_a_kept_closed_state_is_the_lift_of_execute(executor):
    lifted = executor.execute(POWER_GRASP, 0.0, lift=True)
    closed = executor.execute(POWER_GRASP, 0.0)
    state = copy.copy(executor.data)
    held = hold_closed(executor, closed, DIRECTIONS[:2], FULL_HOLD)  # moves the data on
    mujoco.mj_copyData(executor.data, executor.model, state)
    ok, displacement, steps = executor.lift()
    assert (ok, displacement) == (lifted.lift_ok, lifted.lift_displacement)
    assert closed.steps + steps == lifted.steps and closed.contacts == lifted.contacts
    again = hold_test(executor, POWER_GRASP, 0.0, DIRECTIONS[:2], FULL_HOLD)
    assert np.array_equal(held.displacement, again.displacement)


def test_bad_rest_settings_are_refused():
    for bad in ({"rest_steps": 0}, {"rest_speed": 0.0}, {"rest_margin": 0.0}, {"rest_margin": 2}):
        with pytest.raises(ValueError):
            HoldSettings(**bad)
    assert HoldSettings(rest_steps=60).rest_checks == 3  # rounded up to whole checks
    assert HoldSettings().early_stop and not FULL_HOLD.early_stop
