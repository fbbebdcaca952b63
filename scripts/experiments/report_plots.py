"""The results report's plots (matplotlib, SVG): distinct grasps against physics evaluations and
CPU seconds, and the paper's two figures."""

from __future__ import annotations

from pathlib import Path

from report_tasks import METHODS


def plots(tasks: list[dict], folder: Path, prefix: str = "") -> list[str]:
    """SVG plots beside the report (matplotlib), their names starting with `prefix`; the
    Markdown lines that show them."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return [
            "(No plots: matplotlib is not installed; `pip install matplotlib` and run again.)",
            "",
        ]
    folder.mkdir(parents=True, exist_ok=True)
    shown = []
    for obj in sorted({t["object"] for t in tasks}):
        for lattice in ("default", "coarse"):
            mine = [t for t in tasks if t["object"] == obj and t["lattice"] == lattice]
            if not mine:
                continue
            fig, axes = plt.subplots(1, 2, figsize=(11, 4))
            for method in METHODS:
                runs = [t for t in mine if t["method"] == method]
                if not runs:
                    continue
                t = runs[0]  # first seed: one curve per method
                xs, ys, cs = [], [], []
                distinct_trials = sorted(g["trial"] for g in t["grasps"] if g["distinct"])
                k = 0
                for _, trials, physics, cpu in t["trace"]:
                    while k < len(distinct_trials) and distinct_trials[k] <= trials:
                        k += 1
                    xs.append(physics)
                    cs.append(cpu)
                    ys.append(k)
                axes[0].plot(xs, ys, label=method)
                axes[1].plot(cs, ys, label=method)
            axes[0].set_xlabel("physics evaluations")
            axes[1].set_xlabel("CPU seconds of the search")
            for ax in axes:
                ax.set_ylabel("GraspIt!-distinct grasps")
                ax.grid(alpha=0.3)
            axes[0].legend(fontsize=8)
            fig.suptitle(f"{obj}, {lattice} lattice, seed {mine[0]['seed']}")
            fig.tight_layout()
            name = f"{prefix}distinct-{obj}-{lattice}.svg"
            fig.savefig(folder / name)
            plt.close(fig)
            shown.append(f"![{obj}, {lattice} lattice]({folder.name}/{name})")
    # The paper's two figures: found grasps against episodes, on the coarse lattice.
    for title, methods, name in (
        (
            "found grasps against episodes: value cutoff and none",
            ("td-lambda-plain", "td-lambda-plain-nocut"),
            "paper-cutoff",
        ),
        (
            "found grasps against episodes: RL and brute force",
            ("td-lambda-plain", "td-lambda", "cascade", "brute-force"),
            "paper-rl-vs-brute",
        ),
    ):
        objs = sorted(
            {t["object"] for t in tasks if t["lattice"] == "coarse" and t["method"] in methods}
        )
        if not objs:
            continue
        fig, axes = plt.subplots(1, len(objs), figsize=(5.5 * len(objs), 4), squeeze=False)
        for ax, obj in zip(axes[0], objs, strict=True):
            for method in methods:
                runs = [
                    t
                    for t in tasks
                    if t["object"] == obj and t["lattice"] == "coarse" and t["method"] == method
                ]
                if not runs:
                    continue
                t = runs[0]
                episodes = sorted(g["episode"] for g in t["grasps"])
                ax.step(episodes, range(1, len(episodes) + 1), where="post", label=method)
            ax.set_xlabel("episodes")
            ax.set_ylabel("stable grasps found")
            ax.set_title(obj)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(folder / f"{prefix}{name}.svg")
        plt.close(fig)
        shown.append(f"![{title}]({folder.name}/{prefix}{name}.svg)")
    return [*shown, ""]
