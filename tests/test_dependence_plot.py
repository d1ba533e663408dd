"""train_figures.plot_dependence writes a PNG from synthetic labels, with and without the
friction estimate in the observation, in both control modes. No physics engine."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from softgrasp.envs.labels.oracle_labels import OracleLabel  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.experiments.reporting.train_figures import (  # noqa: E402
    DEPENDENCE_FILE,
    dependence_figure,
    plot_dependence,
)

NAMES = ("weight_n", "deformability_n_per_m", "damping_n_s_per_m", "extent_x_m")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def labels(friction: bool, n: int = 12) -> list[OracleLabel]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        mu = float(rng.uniform(0.3, 1.0))
        spec = ObjectSpec(("box", "sphere", "cylinder")[i % 3], (0.04, 0.04, 0.04),
                          0.05 + 0.01 * i, 300.0 * 1.5 ** i, friction=mu)
        w, d = spec.mass_kg * 9.81, spec.spring_stiffness_n_per_m
        o = [w, d, 0.1, 0.04] + ([mu * (1 + 0.03 * (-1) ** i)] if friction else [])
        f = 0.55 * w / mu * (1 + 30.0 / d)
        out.append(OracleLabel(spec, np.array(o, np.float32), f, f / d / 2, True, True, 5))
    out.append(OracleLabel(out[0].spec, out[0].observation, math.inf, 0.0, False, True, 9))
    return out


@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize("mode", ["force", "displacement"])
def test_writes_a_png(tmp_path, friction, mode):
    names = NAMES + (("friction",) if friction else ())
    path = plot_dependence(tmp_path, labels(friction), names, control_mode=mode)
    assert path == tmp_path / DEPENDENCE_FILE
    assert path.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize("friction", [False, True])
def test_panels_and_points(friction):
    """One panel per claimed dependence; the infeasible label is left out and said so;
    the friction panel shows the estimate only when the robot observes one."""
    import matplotlib.pyplot as plt

    names = NAMES + (("friction",) if friction else ())
    fig = dependence_figure(labels(friction), names, "displacement")
    try:
        ax_d, ax_mu, ax_t = fig.axes[:3]
        assert len(fig.axes) == 3
        assert sum(len(c.get_offsets()) for c in ax_d.collections) == 12
        # each label once as its true μ, and once more as the estimate when observed
        assert sum(len(c.get_offsets()) for c in ax_mu.collections) == 12 * (1 + friction)
        assert sum(len(c.get_offsets()) for c in ax_t.collections) == 12
        assert ax_d.get_xscale() == "log" and ax_t.get_yscale() == "log"
        assert "N/m" in ax_d.get_xlabel() and "mm" in ax_t.get_ylabel()
        caption = fig.texts[0].get_text()
        assert "12 feasible training labels (1 infeasible left out)" in caption
        assert ("estimate" in caption) == friction
    finally:
        plt.close(fig)


def test_force_mode_has_no_travel_panel():
    import matplotlib.pyplot as plt

    fig = dependence_figure(labels(False), NAMES, "force")
    try:
        assert len(fig.axes) == 2
    finally:
        plt.close(fig)


def test_no_feasible_label_still_draws(tmp_path):
    bad = [lab for lab in labels(False) if not lab.feasible]
    assert plot_dependence(tmp_path, bad, NAMES).read_bytes()[:8] == PNG_MAGIC


def test_bad_arguments_are_named(tmp_path):
    with pytest.raises(ValueError, match="control_mode='position'"):
        plot_dependence(tmp_path, labels(False), NAMES, control_mode="position")
    with pytest.raises(ValueError, match="deformability_n_per_m"):
        plot_dependence(tmp_path, labels(False), ("weight_n",))
