"""Physical verification of a grasp set: lift every grasp and hold it against gravity.

Per grasp, from a fresh state each time (so results are deterministic and independent of the
order and of the number of worker processes), the hand is closed once
(`GraspExecutor.execute(transform, spread)`); its contacts, scored by
`grasp_rl.search.evaluation.score_outcome`, re-simulate the stored ε, and the closed state is
kept. From that state:

1. the lift test (`GraspExecutor.lift`) gives `lift_ok`, bit for bit what
   `execute(transform, spread, lift=True)` gives;
2. the hold test (`grasp_rl.sim.hold.hold_closed`, as DexGraspNet validates grasps): from the
   same closed state again, gravity pulls along +x, -x, +y, -y, +z, -z of the object frame in
   turn (`HOLD_DIRECTIONS`), for up to 1 s each, without the table
   (`HoldSettings.acceleration`: 1 g, or a multiple of the object's weight). By default a
   direction stops as soon as its verdict is settled (`HoldSettings.early_stop`: the object
   lost, or at rest in the hand); `FULL_PROTOCOL` pulls every held direction for the whole
   second, as the verification did before it stopped early;
3. the robust quality (Dex-Net's robust Ferrari–Canny, `RobustSettings`): the palm pose is
   perturbed N times by Gaussian noise (σ of position and of angle, the rotation noise a
   rotation vector applied in the object frame), each sample closes the hand anew and is
   scored as in the search; ``robust_epsilon`` is the mean ε, ``p_force_closure`` the share of
   samples with ε > 0. The noise of a grasp is seeded by the setting's seed and the grasp's
   transform, so it does not depend on the order, the file or the number of workers; with
   σ = 0 every sample is the grasp itself and robust ε equals ε.

What is written back into a grasp (`Verification.applied_to`): ``hold`` (6,) bool per
direction; ``object_in_gripper`` = 1.0 when the object is held in all six directions, else 0.0
(DexGraspNet counts a grasp valid only when all six hold; the per-direction detail is in
``hold``); ``lift_ok``; ``robust_epsilon`` and ``p_force_closure`` (NaN with no samples).

The object comes from the grasp file: its mesh beside the file, with the file's mass, centre
of mass and friction (`verification_object`). Many grasps run in worker processes, one
`GraspExecutor` per process, built once (`verify_grasps`).
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import dataclasses
import multiprocessing
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from grasp_rl.core.cores import available_cores
from grasp_rl.core.interrupt import ignore_sigint, sigint_blocked
from grasp_rl.graspset import HOLD_DIRECTIONS, Grasp, GraspSet
from grasp_rl.objects.model import GraspObject
from grasp_rl.search.evaluation import score_outcome
from grasp_rl.sim.executor import ExecutorSettings, FrameHook, GraspExecutor
from grasp_rl.sim.hold import FULL_HOLD, HoldSettings, hold_closed
from grasp_rl.verify.rebuild import verification_object

__all__ = [
    "DIRECTIONS",
    "FULL_PROTOCOL",
    "GraspVerifier",
    "RobustSettings",
    "Verification",
    "VerifyResult",
    "VerifySettings",
    "apply_verifications",
    "default_workers",
    "verification_object",
    "verify_grasps",
]

_AXES = {"x": 0, "y": 1, "z": 2}
DIRECTIONS = np.array(
    [(1.0 if d[0] == "+" else -1.0) * np.eye(3)[_AXES[d[1]]] for d in HOLD_DIRECTIONS]
)
"""(6, 3) unit pull directions in the object frame, in the order of `HOLD_DIRECTIONS`."""


@dataclass(frozen=True)
class RobustSettings:
    """The pose noise of the robust quality; `samples` = 0 skips it."""

    samples: int = 10
    """Noise samples per grasp, each a full closing of the hand."""
    sigma_position: float = 0.002
    """Standard deviation of the palm position per axis, metres."""
    sigma_angle: float = np.radians(2.0)
    """Standard deviation of the rotation vector per axis, radians."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.samples < 0:
            raise ValueError(f"robust samples must be >= 0, got {self.samples}")
        if not (self.sigma_position >= 0 and self.sigma_angle >= 0):
            raise ValueError("robust sigmas must be >= 0")
        if self.seed < 0:
            raise ValueError(f"robust seed must be >= 0, got {self.seed}")

    def poses(self, transform: npt.ArrayLike) -> np.ndarray:
        """(samples, 4, 4) perturbed palm poses of `transform`, seeded by it and `seed`."""
        t = np.asarray(transform, dtype=np.float64)
        entropy = [self.seed, *np.frombuffer(np.ascontiguousarray(t).tobytes(), np.uint32)]
        rng = np.random.default_rng(np.random.SeedSequence([int(v) for v in entropy]))
        shifts = rng.normal(0.0, 1.0, (self.samples, 3)) * self.sigma_position
        turns = rng.normal(0.0, 1.0, (self.samples, 3)) * self.sigma_angle
        out = np.repeat(t[None], self.samples, axis=0)
        out[:, :3, :3] = Rotation.from_rotvec(turns).as_matrix() @ t[:3, :3]
        out[:, :3, 3] += shifts
        return out


@dataclass(frozen=True)
class VerifySettings:
    """How grasps are verified."""

    hold: HoldSettings = field(default_factory=HoldSettings)
    """The hold test; the default stops each direction early once its verdict is settled
    (`HoldSettings.early_stop`), `FULL_PROTOCOL` holds every direction the whole second."""
    robust: RobustSettings = field(default_factory=RobustSettings)
    executor: ExecutorSettings | None = None
    """Executor settings; None: the defaults, which are what `grasp-rl train` uses."""


FULL_PROTOCOL = VerifySettings(hold=FULL_HOLD)
"""Verification with every held direction pulled for the whole second (no early stop): the
reference the default's verdicts are measured against (`scripts/bench/bench_verify.py
--compare-full`)."""


@dataclass(frozen=True, eq=False)
class Verification:
    """What re-simulating one grasp found."""

    lift_ok: bool
    hold: np.ndarray
    """(6,) bool, held per direction of `HOLD_DIRECTIONS`."""
    hold_displacement: np.ndarray
    """(6,) largest object displacement relative to the palm per direction, metres."""
    epsilon: float
    """ε of the re-simulated contacts."""
    n_contacts: int
    """Contacts of the re-simulated grasp."""
    steps: int = 0
    """Physics steps used: the closing, the lift and the six holds (and the robust
    quality's closings, with `verify_robust`)."""
    robust_epsilon: float = float("nan")
    """Mean ε over the pose-noise samples; NaN with none."""
    p_force_closure: float = float("nan")
    """Share of the pose-noise samples with force closure; NaN with none."""

    @property
    def object_in_gripper(self) -> float:
        """1.0 when the object is held in all six directions, else 0.0."""
        return 1.0 if bool(np.all(self.hold)) else 0.0

    def reproduces(self, grasp: Grasp) -> bool:
        """Whether the re-simulation gave the grasp's stored ε and contact count exactly."""
        return self.epsilon == grasp.epsilon and self.n_contacts == len(grasp.contacts)

    def applied_to(self, grasp: Grasp) -> Grasp:
        """`grasp` with this verification's lift_ok, hold, object_in_gripper and robust
        quality."""
        return dataclasses.replace(
            grasp,
            lift_ok=self.lift_ok,
            hold=self.hold.copy(),
            object_in_gripper=self.object_in_gripper,
            robust_epsilon=self.robust_epsilon,
            p_force_closure=self.p_force_closure,
        )


class GraspVerifier:
    """Verifies grasps on one object; build once (it compiles the scene), call many times."""

    def __init__(self, obj: GraspObject, settings: VerifySettings | None = None) -> None:
        self.obj = obj
        self.settings = settings if settings is not None else VerifySettings()
        self.executor = GraspExecutor(obj, settings=self.settings.executor)

    def verify(
        self, transform: npt.ArrayLike, spread: float, *, recorder: FrameHook | None = None
    ) -> Verification:
        """Lift test, ε and the six-direction hold test of one grasp (no robust quality: see
        `verify_robust`). `recorder` sees the state after every chunk of steps
        (`GraspExecutor.recorder`); the result is the same."""
        executor = self.executor
        executor.recorder = recorder
        try:
            closed = executor.execute(transform, spread)
            _, info = score_outcome(closed, self.obj)
            lift_ok, lift_steps = False, 0
            if not closed.collision:
                # One closing for both tests: the lift and every hold direction start from it.
                state = copy.copy(executor.data)
                lift_ok, _, lift_steps = executor.lift()
                mujoco.mj_copyData(executor.data, executor.model, state)
            held = hold_closed(executor, closed, DIRECTIONS, self.settings.hold)
        finally:
            executor.recorder = None
        return Verification(
            lift_ok=bool(lift_ok),
            hold=held.held,
            hold_displacement=held.displacement,
            epsilon=float(info["epsilon"]),
            n_contacts=closed.n_contacts,
            steps=closed.steps + lift_steps + held.steps,
        )

    def verify_robust(self, transform: npt.ArrayLike, spread: float) -> Verification:
        """`verify`, then the robust quality under the settings' pose noise: what
        `verify_grasps` (and so `grasp-rl verify` and `train`) computes per grasp."""
        verification = self.verify(transform, spread)
        robust, p_closure, steps = self.robust_quality(transform, spread)
        return dataclasses.replace(
            verification,
            steps=verification.steps + steps,
            robust_epsilon=robust,
            p_force_closure=p_closure,
        )

    def robust_quality(self, transform: npt.ArrayLike, spread: float) -> tuple[float, float, int]:
        """Mean ε, share of force closure and physics steps over the pose-noise samples
        (NaN, NaN, 0 with none). A sample in collision counts as ε = 0."""
        poses = self.settings.robust.poses(transform)
        if len(poses) == 0:
            return float("nan"), float("nan"), 0
        eps = np.zeros(len(poses))
        steps = 0
        for k, pose in enumerate(poses):
            outcome = self.executor.execute(pose, spread)
            eps[k] = score_outcome(outcome, self.obj)[1]["epsilon"]
            steps += outcome.steps
        return float(eps.mean()), float(np.mean(eps > 0.0)), steps


@dataclass
class VerifyResult:
    """The verifications of one `verify_grasps` call."""

    results: dict[int, Verification]
    """By grasp index into the set (only the grasps verified)."""
    interrupted: bool
    workers: int
    wall_time_s: float


def default_workers() -> int:
    """The CPU cores this process may run on."""
    return available_cores()


# -- worker processes -------------------------------------------------------------------------
_WORKER: GraspVerifier | None = None


def _init_worker(obj: GraspObject, settings: VerifySettings) -> None:
    global _WORKER
    ignore_sigint()
    _WORKER = GraspVerifier(obj, settings)


def _verify_in_worker(index: int, transform: np.ndarray, spread: float) -> tuple[int, Verification]:
    assert _WORKER is not None, "worker not initialised"
    return index, _WORKER.verify_robust(transform, spread)


def verify_grasps(
    grasps: GraspSet | Iterable[Grasp],
    obj: GraspObject,
    *,
    indices: Iterable[int] | None = None,
    workers: int = 1,
    settings: VerifySettings | None = None,
    on_result: Callable[[int, Verification], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> VerifyResult:
    """Verify the grasps at `indices` (default: all) of `grasps` on `obj`.

    workers: 1 runs in this process; more run that many processes (started with "spawn"), each
        building its `GraspVerifier` once. Results do not depend on it. (With "spawn" a
        script that calls this needs the ``if __name__ == "__main__":`` guard.)
    on_result(index, verification): called in this process as each grasp finishes.
    should_stop(): polled between results; once it returns True no new grasp starts, the
        grasps already running are finished and kept, and the result says `interrupted`.
    """
    gs = list(grasps)
    todo = list(range(len(gs))) if indices is None else [int(i) for i in indices]
    if any(not 0 <= i < len(gs) for i in todo):
        raise ValueError(f"grasp indices must lie in [0, {len(gs)})")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    settings = settings if settings is not None else VerifySettings()
    workers = max(1, min(workers, len(todo)))
    stop = should_stop if should_stop is not None else (lambda: False)
    results: dict[int, Verification] = {}

    def keep(index: int, verification: Verification) -> None:
        results[index] = verification
        if on_result is not None:
            on_result(index, verification)

    t0 = time.perf_counter()
    interrupted = False
    if workers == 1 and todo:
        verifier = GraspVerifier(obj, settings)
        for i in todo:
            if stop():
                interrupted = True
                break
            keep(i, verifier.verify_robust(gs[i].transform, gs[i].spread))
    elif todo:
        interrupted = _in_pool(gs, todo, obj, settings, workers, keep, stop)
    return VerifyResult(results, interrupted, workers, time.perf_counter() - t0)


def _in_pool(
    gs: list[Grasp],
    todo: list[int],
    obj: GraspObject,
    settings: VerifySettings,
    workers: int,
    keep: Callable[[int, Verification], None],
    stop: Callable[[], bool],
) -> bool:
    # "spawn": a forked child would inherit this process's threads' locks (tqdm, BLAS).
    context = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(
        workers, mp_context=context, initializer=_init_worker, initargs=(obj, settings)
    )
    interrupted = False
    try:
        with sigint_blocked():  # the workers start now
            pending = {
                pool.submit(_verify_in_worker, i, gs[i].transform, gs[i].spread) for i in todo
            }
        while pending:
            done, pending = cf.wait(pending, timeout=0.1, return_when=cf.FIRST_COMPLETED)
            for future in done:
                if not future.cancelled():
                    keep(*future.result())
            if not interrupted and stop():
                interrupted = True
                for future in pending:
                    future.cancel()  # what already runs finishes and is kept
    finally:
        # On an error, or a second Ctrl-C, drop what has not started.
        pool.shutdown(wait=True, cancel_futures=True)
    return interrupted


def apply_verifications(grasp_set: GraspSet, results: dict[int, Verification]) -> GraspSet:
    """A copy of `grasp_set` with the verified grasps updated; the others unchanged."""
    return grasp_set.with_grasps(
        results[i].applied_to(g) if i in results else g for i, g in enumerate(grasp_set)
    )
