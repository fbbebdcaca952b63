"""The default verification against the full protocol on mug grasps of the default run, chosen
from the measurement of `scripts/bench/bench_verify.py --compare-full`: held at once, dropped,
and the borderline ones (slow slips that pass 2 cm late in the second, a creeping grasp that
holds, one held 1 mm short of the tolerance, one touched by a single part). The default closes
the hand once and stops a hold direction as soon as the object rests in the hand; its verdicts
must be those of two closings and the whole second."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_rl.objects import load_object
from grasp_rl.sim.hold import FULL_HOLD, HoldSettings, hold_test
from grasp_rl.verify.verifier import DIRECTIONS, FULL_PROTOCOL, GraspVerifier, VerifySettings

# grasp index in the measured set: (spread, the top three rows of the palm pose), exactly.
# fmt: off
GRASPS = {
    0: (0.0, (-2.220446049250313e-16, -1.2246467991473532e-16, 1.0, -0.08, 2.465190328815662e-32, -1.0, -1.2246467991473532e-16, 0.0, 1.0, 0.0, 2.220446049250313e-16, 0.08)),  # noqa: E501
    104: (0.7853981633974483, (1.0, 0.0, 0.0, 0.0, 0.0, -1.0, -1.2246467991473532e-16, 0.04, 0.0, 1.2246467991473532e-16, -1.0, 0.18)),  # noqa: E501
    52: (0.7853981633974483, (-1.0, 1.2246467991473532e-16, 1.4997597826618576e-32, 0.0, 1.2246467991473532e-16, 1.0, 1.2246467991473532e-16, -0.04, 0.0, 1.2246467991473532e-16, -1.0, 0.16)),  # noqa: E501
    62: (3.141592653589793, (0.8660254037844387, -1.1102230246251565e-16, 0.5, 0.0, 0.5, 1.1102230246251565e-16, -0.8660254037844387, 0.08, 0.0, 1.0, 1.1102230246251565e-16, 0.08)),  # noqa: E501
    308: (0.0, (1.0, 0.0, 0.0, 0.0, 0.0, -1.0, -1.2246467991473532e-16, 0.03, 0.0, 1.2246467991473532e-16, -1.0, 0.18)),  # noqa: E501
    97: (0.0, (-2.220446049250313e-16, -1.0, -1.2246467991473532e-16, 0.04, -1.0, 2.220446049250313e-16, 2.465190328815662e-32, 0.0, 0.0, 1.2246467991473532e-16, -1.0, 0.18)),  # noqa: E501
    359: (2.356194490192345, (0.7499999999999998, 0.4330127018922193, -0.5000000000000004, 0.0, -0.43301270189221985, -0.24999999999999994, -0.8660254037844385, 0.08, -0.5, 0.8660254037844387, 2.7755575615628914e-16, 0.11)),  # noqa: E501
    378: (0.0, (-1.0, 1.2246467991473532e-16, 1.4997597826618576e-32, 0.0, 1.2246467991473532e-16, 1.0, 1.2246467991473532e-16, -0.04, 0.0, 1.2246467991473532e-16, -1.0, 0.17)),  # noqa: E501
    288: (3.141592653589793, (-9.71445146547012e-17, 0.4999999999999998, 0.8660254037844388, -0.05, -8.326672684688674e-17, -0.8660254037844388, 0.4999999999999998, -0.05, 1.0, 0.0, 1.249000902703301e-16, 0.12)),  # noqa: E501
}
# fmt: on


# What the full protocol finds for them (lift_ok, held per +x -x +y -y +z -z), and why each is
# in the set.
EXPECTED = {
    0: (True, "111111"),  # held everywhere, at rest after 0.1 s
    104: (False, "111110"),  # dropped along -z within 0.15 s
    52: (True, "111111"),  # held along -z 19.0 mm from where it started
    62: (True, "111111"),  # creeps at 1-2 mm/s in every direction, and holds
    308: (True, "111110"),  # slips along -z at 10 mm/s, past 2 cm at 0.8 s
    97: (False, "010110"),  # slips along +x and +y, speeding up, past 2 cm at 0.95-1 s
    359: (True, "010010"),  # nearly still along +y for 0.7 s (1-4 mm/s), lost at 0.95 s
    378: (True, "100110"),  # held along +x 19.8 mm off; slips along -x at 4 mm/s, lost at 0.65 s
    288: (False, "000000"),  # touched by a single part: held nowhere, though it barely moves
}


def pose(rows: tuple[float, ...]) -> np.ndarray:
    out = np.eye(4)
    out[:3] = np.reshape(rows, (3, 4))
    return out


@pytest.fixture(scope="module")
def mug():
    return load_object("mug")


@pytest.fixture(scope="module")
def reference(mug) -> dict[int, tuple[bool, np.ndarray, np.ndarray]]:
    """The full protocol as it ran with two closings: the lift after one, the whole-second
    holds after the other. (lift_ok, held, displacement) per grasp."""
    executor = GraspVerifier(mug).executor
    out = {}
    for i, (spread, rows) in GRASPS.items():
        lifted = executor.execute(pose(rows), spread, lift=True)
        held = hold_test(executor, pose(rows), spread, DIRECTIONS, FULL_HOLD)
        out[i] = bool(lifted.lift_ok), held.held, held.displacement
    return out


def pattern(held: np.ndarray) -> str:
    return "".join("1" if h else "0" for h in held)


def test_the_set_holds_what_it_was_chosen_for(reference):
    assert {i: (lift, pattern(held)) for i, (lift, held, _) in reference.items()} == EXPECTED


def test_the_default_gives_the_verdicts_of_the_full_protocol(mug, reference):
    verifier = GraspVerifier(mug)
    assert verifier.settings.hold.early_stop  # what grasp-rl verify and train use
    steps = []
    for i, (spread, rows) in GRASPS.items():
        v = verifier.verify(pose(rows), spread)
        lift_ok, held, displacement = reference[i]
        assert (v.lift_ok, pattern(v.hold)) == (lift_ok, pattern(held)), f"grasp {i}"
        assert v.object_in_gripper == float(held.all())
        # A direction stopped early has seen no more of the displacement than the full second.
        assert np.all(v.hold_displacement <= displacement), f"grasp {i}"
        steps.append(v.steps)
    # held at once: the closing, the lift, and 50 steps (the rest window) per direction
    assert steps[0] == verifier.executor.execute(pose(GRASPS[0][1]), GRASPS[0][0]).steps + 280 + 300


def test_the_full_protocol_repeats_two_closings_bit_for_bit(mug, reference):
    spread, rows = GRASPS[378]
    v = GraspVerifier(mug, FULL_PROTOCOL).verify(pose(rows), spread)
    lift_ok, held, displacement = reference[378]
    assert v.lift_ok == lift_ok and np.array_equal(v.hold, held)
    assert np.array_equal(v.hold_displacement, displacement)


def test_a_looser_rest_rule_would_call_slow_slips_held(mug, reference):
    """The set catches a rest rule that is too loose: at 8 mm/s "at rest" and the whole
    tolerance as margin, slips of the set that end past 2 cm are called held."""
    loose = HoldSettings(rest_speed=0.008, rest_margin=1.0)
    executor = GraspVerifier(mug, VerifySettings(hold=loose)).executor
    flipped = []
    for i in (97, 359, 378):
        spread, rows = GRASPS[i]
        lost = ~reference[i][1]
        held = hold_test(executor, pose(rows), spread, DIRECTIONS[lost], loose).held
        flipped += [i] * int(held.sum())
    assert flipped, "the loose rule changed no verdict: the set no longer tests the rest rule"
