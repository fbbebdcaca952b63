"""The hand model and its TorqueSwitch: geometry against the published dimensions, the 1/3
distal coupling, breakaway on a blocked proximal link, symmetric spread, joint limits."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from grasp_rl import hand
from grasp_rl.hand import TorqueSwitch, TorqueSwitchSettings


def _model(obstacle: tuple[np.ndarray, np.ndarray] | None = None) -> mujoco.MjModel:
    """The hand alone (palm at the world origin, held by its weld), optionally with a fixed
    box (centre, half sizes) in the palm frame."""
    spec = hand.get_spec()
    if obstacle is not None:
        centre, half = obstacle
        spec.worldbody.add_geom(
            name="obstacle", type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half
        )
    return spec.compile()


def _in_palm(model: mujoco.MjModel, data: mujoco.MjData, point: np.ndarray) -> np.ndarray:
    palm = model.body(hand.PALM_BODY).id
    return data.xmat[palm].reshape(3, 3).T @ (point - data.xpos[palm])


def _q(model: mujoco.MjModel, data: mujoco.MjData, joint: str) -> float:
    return float(data.qpos[model.joint(joint).qposadr[0]])


def test_open_hand_geometry_matches_the_barrett_dimensions():
    model = _model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    site = data.site(hand.PALM_SITE)
    np.testing.assert_allclose(site.xpos, 0.0, atol=1e-12)
    np.testing.assert_allclose(site.xmat.reshape(3, 3), np.eye(3), atol=1e-12)
    h = hand.PROXIMAL_AXIS_HEIGHT
    expected_axes = {
        "f1_proximal": (0.025, -0.050, h),
        "f2_proximal": (-0.025, -0.050, h),
        "f3_proximal": (0.0, 0.050, h),
    }
    for body, axis in expected_axes.items():
        np.testing.assert_allclose(data.body(body).xpos, axis, atol=1e-12)
    # Fingertips: 70 mm proximal link straight up, then the 55 mm distal link bent 40 deg in.
    bend = hand.DISTAL_BEND
    tip_z = h + hand.PROXIMAL_LENGTH + hand.DISTAL_LENGTH * math.cos(bend)
    inward = hand.DISTAL_LENGTH * math.sin(bend)
    np.testing.assert_allclose(data.site("f3_tip").xpos, (0, 0.05 - inward, tip_z), atol=1e-9)
    np.testing.assert_allclose(data.site("f1_tip").xpos, (0.025, inward - 0.05, tip_z), atol=1e-9)
    np.testing.assert_allclose(data.site("f2_tip").xpos, (-0.025, inward - 0.05, tip_z), atol=1e-9)


def _close_freely(model, data, ts):
    """Run the TorqueSwitch to the end, recording (q_proximal, q_distal) per finger per chunk."""
    ts.reset(data)
    trace = []
    while not ts.done:
        ts.command(data)
        mujoco.mj_step(model, data, nstep=ts.settings.chunk_steps)
        ts.observe(data)
        trace.append(
            [
                (_q(model, data, p), _q(model, data, d))
                for p, d in zip(hand.PROXIMAL_JOINTS, hand.DISTAL_JOINTS, strict=True)
            ]
        )
        assert len(trace) < 200, "the hand never finished closing"
    return np.array(trace)  # (chunks, 3 fingers, 2)


def test_distal_follows_one_third_of_the_proximal_while_closing_freely():
    model = _model()
    data = mujoco.MjData(model)
    ts = TorqueSwitch(model)
    trace = _close_freely(model, data, ts)
    proximal, distal = trace[..., 0], trace[..., 1]
    moving = proximal > 0.2
    assert moving.sum() > 30
    np.testing.assert_allclose(distal[moving], proximal[moving] / 3.0, atol=0.025)
    # A miss closes fully: proximal at its limit, distal at a third of it, nothing locked.
    np.testing.assert_allclose(proximal[-1], hand.PROXIMAL_RANGE[1], atol=0.01)
    np.testing.assert_allclose(distal[-1], hand.PROXIMAL_RANGE[1] / 3.0, atol=0.02)
    assert ts.lock_angles == [None, None, None]


def test_blocked_proximal_breaks_away_and_the_distal_keeps_closing():
    # A box across F3's path at 6-8 cm above the palm, in front of its proximal link.
    obstacle = (np.array([0.0, 0.012, 0.07]), np.array([0.01, 0.01, 0.01]))
    model = _model(obstacle)
    data = mujoco.MjData(model)
    ts = TorqueSwitch(model)
    trace = _close_freely(model, data, ts)
    f3 = hand.FINGERS.index("f3")
    lock = ts.lock_angles[f3]
    assert lock is not None and 0.2 < lock < 0.8
    q_p, q_d = trace[-1, f3]
    assert abs(q_p - lock) < 0.01, "the lock must hold the proximal where it stopped"
    assert q_d > hand.DISTAL_RANGE[1] - 0.03, "the distal closes on alone to its limit"
    assert q_d > q_p / 3.0 + 0.5
    # The free fingers are unaffected.
    for f in ("f1", "f2"):
        i = hand.FINGERS.index(f)
        assert ts.lock_angles[i] is None
        np.testing.assert_allclose(trace[-1, i, 0], hand.PROXIMAL_RANGE[1], atol=0.01)


def test_locks_are_off_after_reset():
    obstacle = (np.array([0.0, 0.012, 0.07]), np.array([0.01, 0.01, 0.01]))
    model = _model(obstacle)
    data = mujoco.MjData(model)
    ts = TorqueSwitch(model)
    _close_freely(model, data, ts)
    assert data.eq_active[model.equality("f3_lock").id] == 1
    mujoco.mj_resetData(model, data)
    assert not any(data.eq_active[model.equality(n).id] for n in hand.LOCK_EQUALITIES)


@pytest.mark.parametrize("spread", [0.4, math.pi / 2, 2.8])
def test_spread_moves_f1_and_f2_symmetrically(spread):
    model = _model()
    data = mujoco.MjData(model)
    data.ctrl[model.actuator(hand.SPREAD_ACTUATOR).id] = spread
    mujoco.mj_step(model, data, nstep=400)
    q1, q2 = _q(model, data, "f1_spread"), _q(model, data, "f2_spread")
    assert abs(q1 - spread) < 0.01 and abs(q1 - q2) < 1e-3
    tip1 = _in_palm(model, data, data.site("f1_tip").xpos)
    tip2 = _in_palm(model, data, data.site("f2_tip").xpos)
    np.testing.assert_allclose(tip1 * [-1, 1, 1], tip2, atol=1e-3)  # mirror about x = 0
    # The proximal axis swings on a 50 mm knuckle about the spread axis, outward from -y.
    axis1 = _in_palm(model, data, data.body("f1_proximal").xpos)
    expected = (0.025 + 0.05 * math.sin(q1), -0.05 * math.cos(q1), hand.PROXIMAL_AXIS_HEIGHT)
    np.testing.assert_allclose(axis1, expected, atol=1e-3)


def test_joint_limits_hold_against_overload():
    model = _model()
    for joint, (lo, hi) in hand.JOINT_RANGES.items():
        np.testing.assert_allclose(model.joint(joint).range, (lo, hi), atol=1e-6)
    data = mujoco.MjData(model)
    # Drive every joint to one end, then push it further with twice its servo's torque.
    push = {
        **dict.fromkeys(hand.SPREAD_JOINTS, 2 * hand.SPREAD_TORQUE_LIMIT),
        **dict.fromkeys(hand.PROXIMAL_JOINTS, 2 * hand.PROXIMAL_TORQUE_LIMIT),
        **dict.fromkeys(hand.DISTAL_JOINTS, 2 * hand.DISTAL_TORQUE_LIMIT),
    }
    for end, sign in ((1, 1.0), (0, -1.0)):
        for name in hand.ACTUATORS:
            data.ctrl[model.actuator(name).id] = model.actuator(name).ctrlrange[end]
        data.qfrc_applied[:] = 0.0
        peak = dict.fromkeys(hand.JOINT_RANGES, 0.0)
        for _ in range(60):
            mujoco.mj_step(model, data, nstep=10)
            for joint, (lo, hi) in hand.JOINT_RANGES.items():
                q = _q(model, data, joint)
                peak[joint] = max(peak[joint], q - hi, lo - q)
        # Driven by the servos alone, a joint never overshoots its limit by more than ~1 deg.
        assert max(peak.values()) < 0.02, peak
        for joint, torque in push.items():
            data.qfrc_applied[model.joint(joint).dofadr[0]] = sign * torque
        mujoco.mj_step(model, data, nstep=300)
        for joint, (lo, hi) in hand.JOINT_RANGES.items():
            assert abs(_q(model, data, joint) - (hi if sign > 0 else lo)) < 0.005, joint


def test_settings_are_checked():
    with pytest.raises(ValueError):
        TorqueSwitchSettings(chunk_steps=0)
    with pytest.raises(ValueError):
        TorqueSwitchSettings(breakaway_fraction=1.5)
    with pytest.raises(ValueError, match="lacks"):
        TorqueSwitch(mujoco.MjModel.from_xml_string("<mujoco/>"))
