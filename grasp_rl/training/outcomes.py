"""How the grasp trials of a run ended, counted for every method from the loop's records.

Each trial is one of `OUTCOMES`, read from the `Evaluation` that ends an episode (every
method's `EpisodeRecord` carries it): ``collision`` (the open hand was in the object or the
table), ``miss`` (fewer than two contacts, physics or prescreen), ``no_force_closure``
(contacts, epsilon = 0, or a *weak* grasp: epsilon below the reward rule's minimum),
``stable`` (what the reward rule calls stable) and, in a search for distinct grasps only
(``[env] distinct``), ``duplicate`` (the same grasp as one found already, answered without
physics). A run that finds no grasp then says why.
The counts sum to the run's grasp trials; the summaries add ``held``, how many of the grasps
found hold in all six directions once `grasp-rl verify` has tested them (None before).
"""

from __future__ import annotations

from typing import Any

from grasp_rl.search.evaluation import Evaluation

OUTCOMES: tuple[str, ...] = ("miss", "collision", "no_force_closure", "duplicate", "stable")
"""The ways a trial ends, in the order the summaries list them."""


def outcome_of(evaluation: Evaluation) -> str:
    """The `OUTCOMES` name of one trial: from its source and the reward rule's terms
    (grasp_rl.search.reward), whose non-zero term names the outcome; with a reward constant
    set to 0 a trial without contacts counts as a miss."""
    if evaluation.stable:
        return "stable"
    terms = evaluation.terms
    if evaluation.source == "duplicate":
        return "duplicate"
    if evaluation.source == "collision" or terms.get("collision", 0.0) != 0.0:
        return "collision"
    if evaluation.source == "prescreen" or terms.get("miss", 0.0) != 0.0:
        return "miss"
    if terms.get("no_closure", 0.0) != 0.0:
        return "no_force_closure"
    return "miss" if evaluation.n_contacts < 2 else "no_force_closure"


def empty_counts() -> dict[str, int]:
    return dict.fromkeys(OUTCOMES, 0)


def read_counts(data: Any) -> dict[str, int]:
    """Counts from a checkpoint (zeros for one written before runs counted outcomes)."""
    counts = empty_counts()
    if isinstance(data, dict):
        counts.update({k: int(v) for k, v in data.items() if k in counts})
    return counts


def describe(outcomes: dict[str, Any]) -> str:
    """``missed 200, collided 0, no force closure 112, stable 0[, held 3]`` for a final line."""
    text = (
        f"missed {outcomes['miss']}, collided {outcomes['collision']}, "
        f"no force closure {outcomes['no_force_closure']}, "
        + (f"duplicate {outcomes['duplicate']}, " if outcomes.get("duplicate") else "")
        + f"stable {outcomes['stable']}"
    )
    if outcomes.get("held") is not None:
        text += f", held {outcomes['held']}"
    return text
