# ruff: noqa: E501 - the docstring tables keep one row per line, as Gymnasium writes them
"""The GripForce-v0 report from results.json alone: a markdown table and three figures.

| figure | shows |
|---|---|
| ``force_vs_time.png`` | each controller's commanded and sensed grip force through test episode 0, the quasi-static minimum, the phases and the slip events |
| ``load_vs_grip.png`` | sensed grip force against the true load, every lifted step of episode 0, with the slip line grip = load / (2 mu) |
| ``slip_events.png`` | slip events per episode of each controller over the test objects |
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

COLUMNS = (("success_rate", "success", "{:.1%}"), ("slipped", "slipped", "{}"),
           ("dropped", "dropped", "{}"), ("crushed", "crushed", "{}"),
           ("median_grip_over_min", "median grip / min", "{:.2f}"),
           ("p90_grip_over_min", "p90 grip / min", "{:.2f}"),
           ("median_total_slip_mm", "median slip (mm)", "{:.2f}"),
           ("mean_slip_events", "slip events / episode", "{:.2f}"))


def _fmt(fmt: str, value: Any) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "–"
    return fmt.format(value)


def results_table(results: dict[str, Any]) -> str:
    lines = ["| controller | " + " | ".join(c[1] for c in COLUMNS) + " |",
             "|---|" + "---|" * len(COLUMNS)]
    for name, s in results["summary"].items():
        lines.append(f"| {name} | " + " | ".join(_fmt(f, s[k]) for k, _, f in COLUMNS) + " |")
    return "\n".join(lines)


def _residual_text(rl: dict[str, Any]) -> str:
    """What the policy's action 0 commands; results made before the option say nothing."""
    if "residual_base" not in rl:
        return ""
    k = f"{rl['residual_scale']:g}"
    law = f"F_base + {k} a F_ref" if rl["residual_form"] == "additive" else f"F_base exp({k} a)"
    return f", the action a residual on the {rl['residual_base']}'s force ({law})"


def report_markdown(results: dict[str, Any]) -> str:
    p, cfg, t = results["provenance"], results["config"], results["timings"]
    n = next(iter(results["summary"].values()))["episodes"]
    tg = results.get("targets", {})
    lines = [
        "# GripForce-v0: grip-force controllers on unseen objects", "",
        f"Made at commit `{p['commit']}`{' (dirty)' if p['dirty'] else ''} by `{p['command']}`.",
        "",
        f"{n} `{cfg['test_family']}` objects ({cfg['backend']} backend), one episode each "
        "per controller with the same disturbances; table from "
        f"{results['table_entries']} `{cfg['train_family']}` oracle labels; SB3 "
        f"{', '.join(cfg['rl']['algorithms'])} at {cfg['rl']['total_timesteps']} steps each "
        f"after a BC warm start from {cfg['rl']['bc_episodes']} reflex episodes"
        f"{_residual_text(cfg['rl'])}. Grip / min is "
        "the time-averaged grip force over the time-averaged quasi-static minimum "
        "load(t) / (2 mu) from lift to end, over successful episodes.", "",
        results_table(results), "",
    ]
    if tg:
        lines += [f"Targets, for the best learned controller `{tg['controller']}`: "
                  + ", ".join(f"{k} {'met' if v else 'missed'}" for k, v in tg.items()
                              if k != "controller") + ".", ""]
    lines += [f"Run time: labels {t['labels_s']:.0f} s, training {t['train_s']:.0f} s, "
              f"evaluation {t['evaluate_s']:.0f} s, total {t['total_s']:.0f} s.", "",
              "![force vs time](force_vs_time.png)", "", "![load vs grip](load_vs_grip.png)",
              "", "![slip events](slip_events.png)", ""]
    return "\n".join(lines)


def write_figures(results: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traces = results["example_traces"]
    dt = results["control_dt_s"]
    friction = results["objects"][0]["friction"]
    fig, axes = plt.subplots(len(traces), 1, figsize=(8, 2.0 * len(traces)), sharex=True)
    for ax, (name, rows) in zip(np.atleast_1d(axes), traces.items(), strict=True):
        t = np.arange(len(rows)) * dt
        ax.plot(t, [r["command_n"] for r in rows], label="command")
        ax.plot(t, [r["grip_force_n"] for r in rows], label="grip (sensed)")
        ax.plot(t, [r["min_force_n"] for r in rows], "k--", label="quasi-static min")
        ev = [i for i, r in enumerate(rows) if r["slip_event"]]
        ax.plot(t[ev], [rows[i]["grip_force_n"] for i in ev], "rv", label="slip event")
        ax.set_ylabel("N")
        ax.set_title(name, fontsize=9)
    np.atleast_1d(axes)[0].legend(fontsize=7, ncol=4)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out / "force_vs_time.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 4))
    top = 0.0
    for name, rows in traces.items():
        lifted = [r for r in rows if r["load_n"] > 0]
        load = [r["load_n"] for r in lifted]
        ax.plot(load, [r["grip_force_n"] for r in lifted], ".", label=name, alpha=0.7)
        top = max([top, *load])
    line = np.linspace(0.0, top, 2)
    ax.plot(line, line / (2.0 * friction), "k--", label="load / (2 mu)")
    ax.set_xlabel("load (N)")
    ax.set_ylabel("grip force (N)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "load_vs_grip.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3))
    names = list(results["episodes"])
    ax.boxplot([[r["slip_events"] for r in results["episodes"][n]] for n in names])
    ax.set_xticks(range(1, len(names) + 1), names, rotation=20, fontsize=7)
    ax.set_ylabel("slip events / episode")
    fig.tight_layout()
    fig.savefig(out / "slip_events.png", dpi=110)
    plt.close(fig)


def write_report(results: dict[str, Any], out: Path) -> None:
    write_figures(results, out)
    (out / "report.md").write_text(report_markdown(results))


BLOCK_NAME = "grip_force"
"""The paper-mode experiment's block: ``<!-- grip_force:results -->`` ... its end marker."""


def block_markers(name: str = BLOCK_NAME) -> tuple[str, str]:
    """The start and end markers of the block ``name``."""
    return f"<!-- {name}:results -->", f"<!-- /{name}:results -->"


BLOCK_START, BLOCK_END = block_markers()
RESULTS_PATH = Path("docs/grip_force_results.json")
FIGURE_DIR = Path("docs/grip_force")
"""Where ``publish`` draws the figures of the published results file."""
DOCS = (Path("docs/grip_force.md"),)
"""The documents whose grip_force:results block ``publish`` fills."""
FIGURES = (("force vs time", "force_vs_time.png"), ("load vs grip", "load_vs_grip.png"),
           ("slip events", "slip_events.png"))


class PublishedRun(NamedTuple):
    """One published experiment: its block's name, results file, figures and documents."""

    block: str
    results_path: Path
    figure_dir: Path
    docs: tuple[Path, ...]


PUBLISHED = (PublishedRun(BLOCK_NAME, RESULTS_PATH, FIGURE_DIR, DOCS),
             PublishedRun("grip_force_material", Path("docs/grip_force_material_results.json"),
                          Path("docs/grip_force_material"), DOCS))
"""The paper-mode experiment (configs/grip_force.yaml) and the one on material objects
(configs/grip_force_material.yaml)."""


def block_body(results: dict[str, Any], doc_path: Path,
               figure_dir: Path | None = None) -> str:
    """The block's text for ``doc_path``: the report without its title, then the figure
    links relative to ``doc_path``'s folder (none when ``figure_dir`` is None)."""
    body = report_markdown(results).split("\n", 2)[2]  # drop the report's own title
    body = body.split("![force vs time]")[0].rstrip()
    if figure_dir is not None:
        rel = Path(os.path.relpath(figure_dir, Path(doc_path).parent)).as_posix()
        body += "\n\n" + "\n\n".join(f"![{alt}]({rel}/{name})" for alt, name in FIGURES)
    return body


def render(text: str, results: dict[str, Any], doc_path: Path,
           figure_dir: Path | None = None, block: str = BLOCK_NAME) -> str:
    """``text`` with its one block ``block`` rewritten from ``results``."""
    start, end = block_markers(block)
    if text.count(start) != 1 or text.count(end) != 1:
        raise ValueError(f"{doc_path} needs exactly one {start} ... {end} block")
    head, rest = text.split(start)
    _, tail = rest.split(end)
    return f"{head}{start}\n{block_body(results, doc_path, figure_dir)}\n{end}{tail}"


def publish(results_path: Path, *doc_paths: Path, figure_dir: Path | None = None,
            block: str = BLOCK_NAME) -> None:
    """Rewrite the block ``block`` of every ``doc_paths`` from ``results_path``; with
    ``figure_dir``, draw the figures there from the same file and link them from each
    block."""
    results = json.loads(Path(results_path).read_text())
    if figure_dir is not None:
        Path(figure_dir).mkdir(parents=True, exist_ok=True)
        write_figures(results, Path(figure_dir))
    for doc in doc_paths:
        Path(doc).write_text(render(Path(doc).read_text(), results, Path(doc), figure_dir,
                                    block))


def main() -> int:
    """``python -m softgrasp.experiments.grip.figures``: publish every results file of
    ``PUBLISHED`` into its documents."""
    for run in PUBLISHED:
        publish(run.results_path, *run.docs, figure_dir=run.figure_dir, block=run.block)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["PUBLISHED", "block_body", "block_markers", "publish", "render", "report_markdown",
           "results_table", "write_report"]
