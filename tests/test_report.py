"""The evaluation report explains itself: preamble, glossary, captions, relative paths and
readable figures; and train.py's learning-curve figure. No physics engine: fake labels."""

from __future__ import annotations

import math
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from softgrasp.envs.labels.oracle_labels import OracleLabel  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.rig.trial import GraspOutcome  # noqa: E402
from softgrasp.experiments.reporting import figures  # noqa: E402
from softgrasp.experiments.reporting.report import (  # noqa: E402
    METHOD_GLOSSARY,
    METRIC_GLOSSARY,
    methods_table_markdown,
    print_summary,
    write_report,
)
from softgrasp.experiments.reporting.train_figures import plot_learning_curves  # noqa: E402
from softgrasp.experiments.results import object_counts, probe_error_summary  # noqa: E402
from softgrasp.experiments.scoring import METHODS, PREQUENTIAL, score  # noqa: E402

N_SCORED = 8
# Scored objects whose probe is not typical: (index, how), each for its own reason.
ATYPICAL = {2: "fit_refused", 5: "poor_fit", 6: "large_error"}


def spec(i: int, shape: str = "box") -> ObjectSpec:
    return ObjectSpec(shape, (0.04, 0.04, 0.04), 0.05 + 0.01 * i, 300.0 * 1.6 ** i)


def label(i: int) -> tuple[OracleLabel, float]:
    """A scored label with its probe, and its true D."""
    s = spec(i, ("box", "sphere", "cylinder", "capsule")[i % 4])
    true_d = s.spring_stiffness_n_per_m
    d = true_d * (1.0 + 0.01 * ((-1) ** i))
    if ATYPICAL.get(i) == "large_error":
        d = 0.2 * true_d
    known = np.array([0.4, 0.9, 1.4, 1.9])
    x = known / d
    probe = {"deformability_r_squared": 0.62 if ATYPICAL.get(i) == "poor_fit" else 0.9999,
             "forces_n": known.tolist(), "displacements_m": x.tolist()}
    if i % 2 == 0:  # half the probes carry the (coming) fit flag, half do not
        probe["deformability_fit_ok"] = ATYPICAL.get(i) != "fit_refused"
        if ATYPICAL.get(i) == "fit_refused":
            probe["deformability_reason"] = "non-monotone compression"
    w = s.mass_kg * 9.81
    obs = np.array([w, d, 0.1, 0.04, 0.04, 0.04, *known, x[-1]], dtype=np.float32)
    force = 0.9 * w * (1.0 + 0.05 * i)
    return OracleLabel(s, obs, force, 0.001, True, True, 7, probe), true_d


def outcome(kind: str, command: float) -> GraspOutcome:
    return GraspOutcome(kind, command, "force", command, 0.001, 0.05, 0.02, 0.0, 1.0)


def fake_inputs():
    """write_report's arguments for 8 scored objects, 1 infeasible and 1 probe failure."""
    pairs = [label(i) for i in range(N_SCORED)]
    labels = [p[0] for p in pairs]
    d_true = [p[1] for p in pairs]
    infeasible = OracleLabel(spec(20, "sphere"), labels[0].observation, math.inf, 0.0, False,
                             True, 9, labels[0].probe,
                             infeasible_reason="no force up to 30 N lifted it")
    broken = OracleLabel(spec(21, "capsule"), np.zeros(11, np.float32), math.inf, 0.0, False,
                         True, 0, {"error": "the probe failed: diverged"},
                         infeasible_reason="the probe failed: SimulationDiverged: diverged")
    requested = [*labels, infeasible, broken]
    oracle = [lab.force_n for lab in labels]
    factor = {"table_nearest": 1.05, "table_interpolated": 1.04, "table_recursive": 1.03,
              "sb3": 1.6, "sb3_warm_start": 1.05, "supervised": 1.04, "coulomb_baseline": 0.97,
              "coulomb_probed": 1.01, "weight_ratio": 1.05,
              "fos_baseline": 1.3, "max_force": None, "table_calibrated": 1.02,
              "table_online": 1.02, "sb3_calibrated": 1.1, "sb3_online": 1.08,
              "supervised_calibrated": 1.02, "supervised_online": 1.02,
              "sb3_warm_start_calibrated": 1.02, "sb3_warm_start_online": 1.02}
    commands, outcomes = {}, {}
    for m, k in factor.items():
        commands[m] = [10.0 if k is None else k * f for f in oracle]
        outcomes[m] = [outcome("success" if c >= f or m == "max_force" else "slipped", c)
                       for c, f in zip(commands[m], oracle, strict=True)]
    methods = {m: score(outcomes[m], oracle, [1e-4] * N_SCORED) for m in METHODS}
    curve = [{"round": r, **score(outcomes["table_recursive"], oracle, [1e-4] * N_SCORED)}
             for r in range(4)]
    results = {
        "schema_version": 2, "run": "runs/quick", "objects": "unseen", "backend": "particles",
        "sb3_trained_on": "particles", "counts": object_counts(requested),
        "methods": methods, "methods_skipped": {},
        "probe": probe_error_summary([float(lab.observation[1]) for lab in labels], d_true),
        "table_recursive_scoring": PREQUENTIAL, "refinement_curve": curve,
        "baselines": {"nominal_friction": 0.6, "weight_ratio_f_over_w": 0.95},
        "outside_table_hull_rate": 0.25,
        "provenance": {"commands": ["python train.py --config configs/quick.yaml --out"
                                    " runs/quick", "python evaluate.py --run runs/quick"
                                    " --out reports/quick"],
                       "commit": "abc123", "train_commit": "abc123", "dirty": False},
        "wall_time_s": 12.0,
    }
    return results, labels, d_true, commands, oracle, outcomes


@pytest.fixture(scope="module")
def fake():
    return fake_inputs()


@pytest.fixture(scope="module")
def report(fake, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    path = write_report(out, *fake)
    return out, path.read_text()


def test_preamble_states_what_was_run_and_what_was_left_out(fake, report):
    _, md = report
    preamble = md.split("## Results")[0]
    assert "`runs/quick`" in preamble and "particles" in preamble and "`unseen`" in preamble
    for line in ("requested: 10", "scored: 8", "infeasible: 1", "probe failures: 1"):
        assert line in preamble, line
    assert "2 of 10 objects were excluded" in preamble
    for e in fake[0]["counts"]["excluded"]:
        assert e["object"] in preamble and e["shape"] in preamble
    assert "no force up to 30 N lifted it" in preamble and "SimulationDiverged" in preamble
    assert "python evaluate.py --run runs/quick" in preamble


def test_glossary_defines_every_method_and_metric(report):
    _, md = report
    glossary = md.split("## Glossary")[1]
    for term in [*METHODS, *METRIC_GLOSSARY]:
        assert f"**{term}**" in glossary, term
    assert set(METHOD_GLOSSARY) == set(METHODS)
    for word in ("Wilson", "F/F* − 1", "convex hull", "N/m", "iterative lifting",
                 "prequential"):
        assert word in glossary, word


def test_every_figure_exists_with_a_caption_and_a_relative_link(report):
    out, md = report
    links = re.findall(r"!\[Figure (\d+)\]\(([^)]+)\)", md)
    assert [int(k) for k, _ in links] == [1, 2, 3, 4]
    for k, name in links:
        assert "/" not in name and (out / name).is_file(), name
        assert re.search(rf"\n\*Figure {k}\. \w.{{80,}}\*\n", md), f"no caption for {k}"
    assert md.count("*Figure ") == len(links)


def test_report_holds_no_absolute_path(report):
    out, md = report
    assert str(out) not in md and str(out.resolve()) not in md
    assert not re.search(r"(^|[\s`(\[])(/[\w.-]+)+", md, re.M), "an absolute path"
    assert not re.search(r"[A-Za-z]:\\\\", md)


def test_excess_axis_is_log_scaled_and_shows_both_ends(fake):
    fig = figures.methods_figure(fake[0])
    excess = fig.axes[1]
    assert excess.get_xscale() == "symlog"
    lo, hi = excess.get_xlim()
    assert hi > 100 * fake[0]["methods"]["max_force"]["p90_excess_force"]
    assert lo <= 100 * fake[0]["methods"]["table_recursive"]["median_excess_force"]
    assert fake[0]["methods"]["coulomb_baseline"]["median_excess_force"] is None  # drawn too
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_fig5_draws_only_typical_probes_and_the_report_lists_the_others(fake, report):
    _, labels, d_true, *_ = fake
    checks = figures.check_probes(labels, d_true)
    bad = {c.index for c in checks if c.why is not None}
    assert bad == set(ATYPICAL)
    picks = figures.fig5_picks(checks)
    assert picks and not {c.index for c in picks} & bad
    assert [c.measured_d for c in picks] == sorted(c.measured_d for c in picks)
    assert "fit refused (non-monotone compression)" in checks[2].why
    assert "R²" in checks[5].why and "D error" in checks[6].why
    _, md = report
    listed = md.split("Atypical probes")[1].split("## Figure 2")[0]
    for i in ATYPICAL:
        c = checks[i]
        assert c.object in listed and c.shape in listed
        assert f"{c.measured_d:.0f}" in listed and f"{c.true_d:.0f}" in listed


def test_probe_without_any_fit_flag_or_truth_is_handled(fake):
    _, labels, d_true, *_ = fake
    assert "deformability_fit_ok" not in labels[1].probe
    checks = figures.check_probes([labels[1], labels[3]], [d_true[1], math.nan])
    assert checks[0].why is None  # no fit flag: judged by R² and the D error alone
    assert checks[1].why == "true D unknown"


def _overlapping_tick_labels(fig) -> list[str]:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    clashes = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            boxes = [(t.get_text(), t.get_window_extent(renderer))
                     for t in axis.get_ticklabels(which="both")
                     if t.get_visible() and t.get_text()]
            clashes += [f"{a} / {b}" for i, (a, ba) in enumerate(boxes)
                        for b, bb in boxes[i + 1:] if ba.overlaps(bb)]
    return clashes


def test_figures_have_labelled_axes_integer_rounds_and_no_overlapping_ticks(fake):
    import matplotlib.pyplot as plt

    results, labels, d_true, commands, oracle, outcomes = fake
    checks = figures.check_probes(labels, d_true)
    made = {"deformability": figures.deformability_figure(labels, checks),
            "commands": figures.commands_figure(commands, oracle, outcomes),
            "methods": figures.methods_figure(results),
            "refinement": figures.refinement_figure(results["refinement_curve"])}
    for name, fig in made.items():
        fig.tight_layout()
        assert _overlapping_tick_labels(fig) == [], name
        for ax in fig.axes:
            if ax.axison:
                assert ax.get_xlabel(), (name, ax.get_title())
                shares_y = len(ax.get_shared_y_axes().get_siblings(ax)) > 1
                assert ax.get_ylabel() or shares_y, (name, ax.get_title())
    for ax in made["refinement"].axes:
        lo, hi = ax.get_xlim()
        ticks = [t for t in ax.get_xticks() if lo <= t <= hi]
        assert ticks and all(float(t).is_integer() for t in ticks)
        assert ax.get_ylabel()
    for fig in made.values():
        plt.close(fig)


def test_methods_table_keeps_its_format(fake):
    table = methods_table_markdown(fake[0])
    lines = table.splitlines()
    assert lines[0] == ("| method | success | 95% interval | median excess | p90 excess |"
                        " max excess | slip | drop | crush | shake held, vertical (median, p10) |"
                        " shake held, horizontal (median, p10) | held strain (median, max) |"
                        " decision |")
    assert len(lines) == 2 + len(METHODS) and lines[2].startswith("| table_nearest | ")
    assert lines[2].endswith(" ms |")
    plain = methods_table_markdown(fake[0], timing=False)
    assert "decision" not in plain and " ms |" not in plain


def test_print_summary_prints_every_method(fake, capsys):
    print_summary(fake[0])
    text = capsys.readouterr().out
    assert all(m in text for m in METHODS) and "8 of 10" in text


def test_learning_curves_have_one_labelled_axis_per_quantity(tmp_path):
    csv = tmp_path / "sb3_progress.csv"
    csv.write_text("timesteps,episodes,mean_reward,success_rate,mean_command,wall_s\n"
                   "100,100,0.7,0.9,3.0,1\n200,200,0.8,0.95,2.8,2\n200,200,0.8,0.95,2.8,2\n")
    rows = [{"labels": n, "median_excess_force": 0.1 / n, "success_rate": 0.9}
            for n in (2, 5, 10)]
    path = plot_learning_curves(tmp_path, rows, csv)
    assert path == tmp_path / "learning_curve.png" and path.is_file()
    from softgrasp.experiments.reporting.train_figures import (
        learning_curves_figure,
        read_sb3_progress,
    )

    assert [r["timesteps"] for r in read_sb3_progress(csv)] == [100.0, 200.0]
    fig = learning_curves_figure(rows, read_sb3_progress(csv))
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert len(set(ylabels)) == 4 and all(ylabels)
    assert any("reward" in y for y in ylabels) and any("success" in y for y in ylabels)
    assert all(ax.get_xlabel() for ax in fig.axes)
    (empty := tmp_path / "empty").mkdir()
    assert plot_learning_curves(empty, [], None).is_file()
    assert plot_learning_curves(empty, rows, tmp_path / "missing.csv").is_file()


def test_a_log_axis_narrower_than_a_decade_gets_few_plain_ticks():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([1100, 1900], [0, 1])
    ax.set_xscale("log")
    figures.readable_log_ticks(ax, [1100, 1900])
    fig.tight_layout()
    assert _overlapping_tick_labels(fig) == []
    labels = [t.get_text() for t in ax.xaxis.get_ticklabels(which="both") if t.get_text()]
    assert 1 <= len(labels) <= 6 and "1000" in labels
    plt.close(fig)


def test_objects_without_a_true_d_are_named(fake):
    from softgrasp.experiments.reporting.report import probe_markdown

    results = {**fake[0], "probe": {**fake[0]["probe"], "no_truth": [
        {"object": "abc", "shape": "mesh", "reason": "ValueError: open mesh"}]}}
    (line,) = probe_markdown(results)
    assert "No true D for mesh `abc`: ValueError: open mesh." in line


def _headline(md: str) -> str:
    """The paragraph right after report.md's title."""
    title, blank, headline, *_ = md.splitlines()
    assert title == "# softgrasp evaluation" and blank == ""
    return headline


def _sentences(text: str) -> list[str]:
    # Sentences end in ". " before a capital or a digit; "F/F* − 1" and "5.0%" do not split.
    return re.split(r"(?<=\.) (?=[A-Z0-9])", text)


def _said(r: dict) -> str:
    won = round(r["success_rate"] * r["n"])
    return (f"{won} of {r['n']} ({100 * r['success_rate']:.1f}%) at a median"
            f" {100 * r['median_excess_force']:.1f}% above F*")


def test_report_opens_with_three_sentences_from_the_results(fake, report):
    results = fake[0]
    best, learners, left_out = _sentences(_headline(report[1]))
    ms = results["methods"]
    top = max(r["success_rate"] for r in ms.values())
    winner = min((m for m in ms if ms[m]["success_rate"] == top),
                 key=lambda m: ms[m]["median_excess_force"])
    assert best.startswith(f"Of the {len(ms)} methods run, {winner} lifted the most")
    assert _said(ms[winner]).replace("F*", "the minimum lifting force F*") in best
    assert "ranked by success rate, ties broken by the lower median excess" in best
    assert f"table_interpolated) lifted {_said(ms['table_interpolated'])}" in learners
    assert f"(sb3) lifted {_said(ms['sb3'])}" in learners
    gap = 100 * (ms["sb3"]["median_excess_force"] - ms["table_interpolated"]["median_excess_force"])
    assert learners.endswith(f"SB3 lifted as many objects as the table at a median excess"
                             f" {gap:.1f} percentage points higher.")
    assert left_out.startswith("8 of 10 requested objects were scored, and 2 left out: ")
    for e in results["counts"]["excluded"]:
        assert f"`{e['object']}` ({e['shape']}, {e['reason']})" in left_out
    assert left_out.endswith("; every method was run.")


def test_headline_says_when_sb3_is_missing_and_why(fake):
    from softgrasp.experiments.reporting.report import headline_markdown

    results = fake[0]
    why = "runs/quick holds no sb3_model.zip (trained with --agents table)"
    one_out = {**results["counts"], "scored": 9,
               "excluded": results["counts"]["excluded"][:1]}
    # One failure outranks any excess: coulomb_probed, least excess, loses to table_recursive.
    methods = {m: r for m, r in results["methods"].items()
               if m != "sb3" and not m.endswith(("_calibrated", "_online"))}
    methods["coulomb_probed"] = {**methods["coulomb_probed"], "success_rate": 7 / 8,
                                 "median_excess_force": 0.0}
    (text,) = headline_markdown({**results, "counts": one_out, "methods": methods,
                                 "methods_skipped": {"sb3": why}})
    best, learners, left_out = _sentences(text)
    assert best.startswith("Of the 10 methods run, table_recursive lifted the most")
    assert "8 of 8 (100.0%) at a median 3.0% above the minimum lifting force F*" in best
    assert "SB3 (sb3) was not evaluated, so the two cannot be compared here" in learners
    assert f"lifted {_said(methods['table_interpolated'])}" in learners
    (gone,) = one_out["excluded"]
    assert left_out == (f"9 of 10 requested objects were scored, and 1 left out: `{gone['object']}`"
                        f" ({gone['shape']}, {gone['reason']}); sb3 was not run because {why}.")


def test_headline_survives_no_methods_and_no_exclusions(fake):
    from softgrasp.experiments.reporting.report import headline_markdown

    counts = {"requested": 3, "scored": 3, "infeasible": 0, "probe_failed": 0, "excluded": []}
    (text,) = headline_markdown({**fake[0], "counts": counts, "methods": {},
                                 "methods_skipped": {}})
    assert text.startswith("No method was scored")
    assert "the learning table (table_interpolated) was not evaluated" in text.lower()
    assert text.endswith("All 3 requested objects were scored; every method was run.")


def test_headline_counts_many_exclusions_by_reason(fake):
    from softgrasp.experiments.reporting.report import headline_markdown

    many = [{"object": f"obj{i}", "shape": "sphere",
             "reason": "no force up to 30 N lifted it" if i % 3 else "the probe failed: diverged"}
            for i in range(7)]
    counts = {"requested": 15, "scored": 8, "infeasible": 4, "probe_failed": 3, "excluded": many}
    (text,) = headline_markdown({**fake[0], "counts": counts})
    left_out = _sentences(text)[-1]
    assert left_out.startswith("8 of 15 requested objects were scored, and 7 left out (not"
                               " lifted up to the oracle's cap: 4, probe failure: 3; the table"
                               " below names each)")
    assert "obj0" not in left_out
