"""The results report's Markdown tables: distinct grasps by budget, the cascade against each
method, the runs not done yet."""

from __future__ import annotations

import math

from report_tasks import CHECKPOINTS, METHODS, at_physics

RATIO_MARKS = (2000, 10_000)
"""Physics evaluations at which the cascade is set against each method."""


def mean_spread(values: list[float]) -> str:
    if not values:
        return "—"
    mean = sum(values) / len(values)
    if len(values) == 1:
        return f"{mean:.0f}"
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))
    return f"{mean:.0f} ± {sd:.0f}"


def tables(tasks: list[dict]) -> list[str]:
    lines: list[str] = []
    groups = sorted({(t["object"], t["lattice"]) for t in tasks})
    for obj, lattice in groups:
        mine = [t for t in tasks if t["object"] == obj and t["lattice"] == lattice]
        seeds = sorted({t["seed"] for t in mine})
        lines += [
            f"### {obj}, {lattice} lattice ({len(seeds)} seed{'s' if len(seeds) > 1 else ''})",
            "",
            "GraspIt!-distinct grasps (held in all six among them) at each budget of physics "
            "evaluations, and at the end of the run; mean ± standard deviation over seeds; CPU "
            "seconds of the search to the end of the run.",
            "",
        ]
        reached = [c for c in CHECKPOINTS if any(at_physics(t, c) for t in mine)]
        columns = [f"{c:,} evals" for c in reached]
        columns += ["end of run: distinct (held)", "physics evals", "CPU s", "distinct / CPU min"]
        head = "| method | " + " | ".join(columns) + " |"
        lines += [head, "|---" * (len(reached) + 5) + "|"]
        for method in METHODS:
            runs = [t for t in mine if t["method"] == method]
            if not runs:
                continue
            cells = []
            last = None
            for c in reached:
                points = [p for p in (at_physics(t, c) for t in runs) if p is not None]
                if not points:
                    cells.append("—")
                    continue
                last = points
                cells.append(
                    f"{mean_spread([p['distinct'] for p in points])} "
                    f"({mean_spread([p['held_distinct'] for p in points])})"
                    + (f" [{len(points)} of {len(runs)}]" if len(points) < len(runs) else "")
                )
            distinct = [sum(g["distinct"] for g in t["grasps"]) for t in runs]
            held = [sum(g["distinct"] and g["held"] for g in t["grasps"]) for t in runs]
            cells.append(f"{mean_spread(distinct)} ({mean_spread(held)})")
            cells.append(mean_spread([t["summary"]["physics_evaluations"] for t in runs]))
            ends = [
                {"distinct": sum(g["distinct"] for g in t["grasps"]), "cpu_s": t["search_cpu_s"]}
                for t in runs
            ]
            last = ends
            cpu = mean_spread([p["cpu_s"] for p in last]) if last else "—"
            rate = (
                mean_spread([60 * p["distinct"] / max(p["cpu_s"], 1e-9) for p in last])
                if last
                else "—"
            )
            lines.append(f"| {method} | " + " | ".join(cells) + f" | {cpu} | {rate} |")
        lines.append("")
    return lines


def ratios_at(tasks: list[dict], mark: int) -> list[str]:
    """The cascade (and the cascade for distinct grasps) ÷ each method at `mark` physics
    evaluations, default lattice: mean distinct grasps, and mean distinct grasps per CPU
    second of the search to that mark, over the seeds on which both runs reached the mark."""
    lines = [
        f"| object | cascade | method | seeds | distinct at {mark:,}: cascade, method | "
        "cascade ÷ method, distinct per physics evaluation | per CPU second |",
        "|---|---|---|---|---|---|---|",
    ]

    def reached(runs: list[dict]) -> dict[int, dict]:
        points = {t["seed"]: at_physics(t, mark) for t in runs}
        return {seed: p for seed, p in points.items() if p is not None}

    def means(points: list[dict]) -> tuple[float, float]:
        distinct = sum(p["distinct"] for p in points) / len(points)
        rate = sum(p["distinct"] / max(p["cpu_s"], 1e-9) for p in points) / len(points)
        return distinct, rate

    for obj in sorted({t["object"] for t in tasks}):
        mine = [t for t in tasks if t["object"] == obj and t["lattice"] == "default"]
        by_method = {m: reached([t for t in mine if t["method"] == m]) for m in METHODS}
        for ref in ("cascade", "cascade-distinct"):
            for method in METHODS:
                seeds = sorted(by_method[ref].keys() & by_method[method].keys())
                if method == ref or not seeds:
                    continue
                ours = means([by_method[ref][s] for s in seeds])
                theirs = means([by_method[method][s] for s in seeds])
                fp = f"{ours[0] / theirs[0]:.1f}" if theirs[0] else "∞"
                fc = f"{ours[1] / theirs[1]:.1f}" if theirs[1] else "∞"
                lines.append(
                    f"| {obj} | {ref} | {method} | {len(seeds)} | {ours[0]:.0f}, {theirs[0]:.0f}"
                    f" | {fp} | {fc} |"
                )
    return lines


def coverage(tasks: list[dict], planned: list[str]) -> list[str]:
    """Which of the `planned` task names have no finished run yet, grouped by object, lattice
    and method."""
    done = {t["task"] for t in tasks}
    missing = [name for name in planned if name not in done]
    if not missing:
        return [f"All {len(planned)} runs this command plans are done.", ""]
    groups: dict[str, list[str]] = {}
    for name in missing:
        head, seed = name.rsplit("-s", 1)
        groups.setdefault(head, []).append(seed)
    return [
        f"Not run yet: {len(missing)} of the {len(planned)} runs this command plans "
        "(object-lattice-method: seeds):",
        "",
        *(f"- {head}: {', '.join(seeds)}" for head, seeds in groups.items()),
        "",
    ]
