"""One table of the particle backend's speed against its targets, with PyBullet and MuJoCo
measured beside it in the same run.

    python benchmarks/bench_speed.py [--repeats 5] [--episodes 16] [--no-mujoco]
        [--out results/bench_speed.txt]

Rows (docs/speed.md explains each):

* spring updates/s of the full step (springs x copies x steps / s), 125 particles, B = 1,
  8, 32, undamped and damped: the median of ``--repeats`` runs, in *process* CPU time
  (one thread), so other jobs on the machine count less; then B = 32 on two threads of
  one process against two processes of B = 16 (wall time, both cores);
* grasp trials/s of the 27-particle cube: particles B = 1, B = 8 (one thread and two),
  PyBullet, MuJoCo flexcomp (``benchmarks/mujoco_rig.py``; without the ``mujoco`` extra
  these rows are skipped, said on stderr at the start and in a row of the table), and the
  ratios to PyBullet;
* oracle labels/s (``min_grasp_force``, 27 and 125 particles, B = 1, serial and with a
  spare backend guessing the next trial on the other core; PyBullet 27 nodes);
* the static stiffness D each model gives for the same nominal k (particles: the exact
  solve; PyBullet: a fine quasi-static probe) or the same nominal E (MuJoCo);
* env episodes/s with fresh objects (reset = probe, then one grasp), under the exact and the
  fast schedule (``softgrasp.envs.schedule``), on the paper-mode family and its material
  twin: one env (its probes one after the other, and with ``parallel_probes``; and
  PyBullet's, for the ratio), and 8 envs as one process one after another, 8 subprocesses,
  and the native lockstep vector env;
* oracle labels under the fast schedule beside the exact ones, for the paper-mode cube and
  a 200 kPa material cube.

``--compare DIR`` prints instead a before/after table: the env rows and the oracle labels
measured on the checkout in DIR (before) and on this one (after), each in a fresh process
(``--measure KEY``, importing the project from ``BENCH_SPEED_SRC``), alternating which goes
first, ``--rounds`` times; medians. Wall time, and process CPU time where one process does
all the work (the machine is shared: CPU time counts other jobs less).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# This checkout's project (not another one pip installed; BENCH_SPEED_SRC: the checkout
# --compare measures as "before") and mujoco_rig beside us.
SRC = os.environ.get("BENCH_SPEED_SRC") or str(Path(__file__).resolve().parents[1])
sys.path[:0] = [SRC, str(Path(__file__).resolve().parent)]

from optional_extras import missing_extra  # noqa: E402

from softgrasp.envs.model.lattice import discretize  # noqa: E402
from softgrasp.envs.model.objects import ObjectSpec  # noqa: E402
from softgrasp.envs.model.stiffness import static_stiffness_n_per_m  # noqa: E402
from softgrasp.envs.physics.particles.backend import ParticleBackend  # noqa: E402
from softgrasp.envs.rig.oracle import min_grasp_force  # noqa: E402
from softgrasp.envs.rig.trial import TrialSettings, grasp_trial  # noqa: E402

K = 500.0
CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K, friction=0.5)
MATERIAL_CUBE = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, friction=0.5, youngs_modulus_pa=2e5)
DAMPED = ObjectSpec("box", (0.04, 0.04, 0.04), 0.05, K, 0.05, friction=0.5)
ALPHA_125 = 0.01
ALPHA_27 = 0.02
UPDATES_PER_RUN = 1e7
TRIAL_FORCE_N = 1.0  # a success on every backend but MuJoCo's softer grip (see its row)
MUJOCO_FORCE_N = 2.0
BULLET_EPISODES = 3  # a PyBullet episode takes seconds
TARGETS = {
    ("springs", 32, 0.0): 200e6, ("springs", 1, 0.0): 100e6, ("springs", 1, 0.05): 150e6,
    ("springs", 8, 0.05): 150e6, ("springs", 32, 0.05): 150e6,
}


def _row(rows: list[str], what: str, value: str, target: str = "", note: str = "") -> None:
    rows.append(f"| {what} | {value} | {target} | {note} |")
    print(rows[-1], flush=True)


def _spring_rate(spec: ObjectSpec, b: int, repeats: int, threads: int = 1,
                 clock=time.process_time) -> float:
    lat = discretize(spec, alpha_m=ALPHA_125)
    be = ParticleBackend(batch_size=b, threads=threads)
    be.reset(spec, lat)
    be.squeeze_gap(float(np.ptp(lat.points[:, 0])) * 0.99, 0.2)  # contacts on
    be.step(200)
    n = max(10, int(UPDATES_PER_RUN / (lat.num_springs * b)))
    times = []
    for _ in range(repeats):
        t0 = clock()
        be.step(n)
        times.append(clock() - t0)
    return lat.num_springs * b * n / statistics.median(times)


def _worker_rate(args: tuple) -> float:
    os.environ["NUMBA_NUM_THREADS"] = "1"
    b, repeats = args
    return _spring_rate(CUBE, b, repeats, clock=time.perf_counter)


def springs(rows: list[str], repeats: int) -> None:
    for spec in (CUBE, DAMPED):
        mu = spec.spring_damping_n_s_per_m
        for b in (1, 8, 32):
            rate = _spring_rate(spec, b, repeats)
            target = TARGETS.get(("springs", b, mu))
            _row(rows, f"spring updates/s, 125 particles, B={b}, mu={mu:g}", f"{rate / 1e6:.0f} M",
                 f">= {target / 1e6:.0f} M" if target else "",
                 "met" if target and rate >= target else "missed" if target else "")
    threaded = _spring_rate(CUBE, 32, repeats, threads=2, clock=time.perf_counter)
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_worker_rate, [(16, 1)] * 2)  # compile in both
        per = pool.map(_worker_rate, [(16, repeats)] * 2)
    _row(rows, "spring updates/s, B=32, 2 threads, one process (wall)", f"{threaded / 1e6:.0f} M",
         "", "both cores, shared with other jobs")
    _row(rows, "spring updates/s, 2 processes x B=16 (wall, sum)", f"{sum(per) / 1e6:.0f} M")


def _trial_rate(be, spec: ObjectSpec, forces, lat, repeats: int) -> tuple[float, list]:
    out = grasp_trial(be, spec, forces, "force", TrialSettings(), lat)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = grasp_trial(be, spec, forces, "force", TrialSettings(), lat)
        times.append(time.perf_counter() - t0)
    return be.batch_size / statistics.median(times), out


def _label_pair(lat, repeats: int) -> tuple[float, float, object]:
    """Median wall seconds of one oracle label of the cube at B = 1, serial and with a spare
    backend speculating (``softgrasp.envs.rig.oracle_speculation``), alternating which goes
    first."""
    be, spare = ParticleBackend(1), ParticleBackend(1)
    res = min_grasp_force(be, CUBE, lattice=lat)
    min_grasp_force(be, CUBE, lattice=lat, spare=spare)
    times: dict[bool, list[float]] = {False: [], True: []}
    for i in range(max(3, repeats)):
        for speculate in ((False, True) if i % 2 == 0 else (True, False)):
            t0 = time.perf_counter()
            min_grasp_force(be, CUBE, lattice=lat, spare=spare if speculate else None)
            times[speculate].append(time.perf_counter() - t0)
    return statistics.median(times[False]), statistics.median(times[True]), res


def trials_and_labels(rows: list[str], repeats: int, mujoco: bool) -> None:
    from softgrasp.envs.physics.bullet.backend import BulletBackend

    lat27 = discretize(CUBE, alpha_m=ALPHA_27)
    bullet = BulletBackend()
    try:
        bullet_rate, bullet_out = _trial_rate(bullet, CUBE, TRIAL_FORCE_N, lat27, 1)
        t0 = time.perf_counter()
        bullet_label = min_grasp_force(bullet, CUBE, lattice=lat27)
        bullet_label_s = time.perf_counter() - t0
    finally:
        bullet.close()
    p1, out1 = _trial_rate(ParticleBackend(1), CUBE, TRIAL_FORCE_N, lat27, repeats)
    p8, _ = _trial_rate(ParticleBackend(8), CUBE, np.full(8, TRIAL_FORCE_N), lat27, repeats)
    _row(rows, "trials/s, 27 particles, B=1", f"{p1:.1f}", "",
         f"{out1[0].outcome}; {p1 / bullet_rate:.0f}x PyBullet")
    _row(rows, "trials/s, 27 particles, B=8", f"{p8:.1f}", ">= 100x PyBullet",
         f"{p8 / bullet_rate:.0f}x PyBullet: {'met' if p8 / bullet_rate >= 100 else 'missed'}")
    p8t, _ = _trial_rate(ParticleBackend(8, threads=2), CUBE, np.full(8, TRIAL_FORCE_N), lat27,
                         repeats)
    _row(rows, "trials/s, 27 particles, B=8 on 2 threads (both cores)", f"{p8t:.1f}", "",
         f"{p8t / bullet_rate:.0f}x PyBullet on one core")
    _row(rows, "trials/s, PyBullet, 27 nodes", f"{bullet_rate:.2f}", "", bullet_out[0].outcome)
    if mujoco:
        import mujoco_rig

        d27 = static_stiffness_n_per_m(lat27)
        young = d27 * CUBE.size_m[0] / (CUBE.size_m[1] * CUBE.size_m[2])
        flex = mujoco_rig.FlexCube(young_pa=young, side_m=CUBE.size_m[0],
                                   mass_kg=CUBE.mass_kg, friction=CUBE.friction)
        trial = mujoco_rig.squeeze_trial(3, flex, MUJOCO_FORCE_N)
        _row(rows, "trials/s, MuJoCo flexcomp 3x3x3", f"{1.0 / trial.wall_time_s:.3f}", "",
             f"{trial.outcome} at {MUJOCO_FORCE_N:g} N; particles B=1 are"
             f" {p1 * trial.wall_time_s:.0f}x faster")
        mj_label, mj_label_s = mujoco_rig.oracle_label(3, flex)
        _row(rows, "oracle label, MuJoCo flexcomp 3x3x3", f"{mj_label_s:.1f} s", "",
             f"{len(mj_label.trials)} trials (no crush: the scan runs to the cap);"
             f" F* {mj_label.force_n:.3g} N")
        for n in (3, 5):
            rate = mujoco_rig.steps_per_s(n, flex)
            _row(rows, f"steps/s, MuJoCo flexcomp {n}x{n}x{n} (dt {mujoco_rig.DT_S:g} s)",
                 f"{rate:.0f}")
            face, palm = mujoco_rig.static_stiffness_n_per_m(n, flex)
            d_particle = static_stiffness_n_per_m(discretize(CUBE, alpha_m=0.04 / (n - 1)))
            _row(rows, f"static D, {n}x{n}x{n}: particles (k={K:g}) / MuJoCo (E={young:.0f} Pa)",
                 f"{d_particle:.0f} / {face:.0f} N/m", "",
                 f"MuJoCo through its soft contacts: {palm:.0f} N/m")
    for alpha, name in ((ALPHA_27, "27"), (ALPHA_125, "125")):
        serial_s, spare_s, res = _label_pair(discretize(CUBE, alpha_m=alpha), repeats)
        target = "<= 0.3 s" if name == "125" else "<= 0.04 s"
        for label_s, how, note in (
                (serial_s, "B=1", f"{bullet_label_s / serial_s:.0f}x PyBullet"),
                (spare_s, "B=1 + a spare guessing the next trial (both cores)",
                 f"{serial_s / spare_s:.2f}x the serial label, same trials")):
            _row(rows, f"oracle label, {name} particles, {how}", f"{label_s:.2f} s"
                 f" ({1 / label_s:.1f} labels/s)", target,
                 f"{len(res.trials)} trials; " + (
                     f"{_met(label_s <= (0.3 if name == '125' else 0.04))}; ") + note)
    _row(rows, "oracle label, PyBullet, 27 nodes", f"{bullet_label_s:.1f} s", "",
         f"{len(bullet_label.trials)} trials")
    from softgrasp.envs.rig.setup import RigSetup

    d_bullet = RigSetup("bullet").ground_truth_deformability(CUBE)
    _row(rows, f"static D, 3x3x3: particles (k={K:g}) / PyBullet (k={K:g})",
         f"{static_stiffness_n_per_m(lat27):.0f} / {d_bullet:.0f} N/m", "",
         "PyBullet: its fine quasi-static probe (softgrasp.envs.rig.setup)")


def _episodes(vec, episodes: int) -> float:
    n = vec.num_envs
    action = np.zeros((n, 1), dtype=np.float32)
    vec.reset(seed=0)
    vec.step(action)  # warm-up: compiled, connected
    done, t0 = 0, time.perf_counter()
    while done < episodes:
        _, _, term, trunc, _ = vec.step(action)
        done += int(np.sum(term | trunc))
    rate = done / (time.perf_counter() - t0)
    vec.close()
    return rate


def _one_env(episodes: int, parallel_probes: bool = False, backend: str = "particles",
             schedule: str = "exact", family: str = "train_paper") -> tuple[float, float]:
    """(wall, CPU) episodes/s of one env, fresh objects."""
    import gymnasium as gym

    import softgrasp.envs

    # Named only when not the default: --compare runs this on checkouts from before them.
    extra = {"parallel_probes": True} if parallel_probes else {}
    extra |= {"schedule": schedule} if schedule != "exact" else {}
    extra |= {"object_family": family} if family != "train_paper" else {}
    env = gym.make(softgrasp.envs.ENV_ID, backend=backend, **extra)
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(episodes):
        env.reset(seed=i + 1)
        env.step(np.zeros(1, dtype=np.float32))
    rates = episodes / (time.perf_counter() - t0), episodes / (time.process_time() - c0)
    env.close()
    return rates


VEC_KINDS = {"serial": "8 envs, one process, one after another",
             "subprocesses": "8 envs, 8 subprocesses",
             "native": "8 envs, native lockstep vector env"}


def _vec_env(kind: str, schedule: str = "exact"):
    import gymnasium as gym

    import softgrasp.envs
    from softgrasp.envs.vector import make_vector_env

    extra = {"schedule": schedule} if schedule != "exact" else {}
    if kind == "serial":
        return make_vector_env(8, native=False, backend="particles", **extra)
    if kind == "subprocesses":
        return make_vector_env(8, asynchronous=True, backend="particles", **extra)
    return gym.make_vec(softgrasp.envs.ENV_ID, num_envs=8, vectorization_mode="vector_entry_point",
                        backend="particles", **extra)


def _met(ok: bool) -> str:
    return "met" if ok else "missed"


def env_rates(rows: list[str], episodes: int) -> None:
    bullet, _ = _one_env(BULLET_EPISODES, backend="bullet")
    _row(rows, "env episodes/s, fresh objects, 1 env, PyBullet", f"{bullet:.2f}")
    one = {}
    for family, kind in (("train_paper", "paper-mode objects"), ("train", "material objects")):
        for schedule in ("exact", "fast"):
            rate, _ = _one_env(episodes, schedule=schedule, family=family)
            one[family, schedule] = rate
            _row(rows, f"env episodes/s, {kind}, 1 env, {schedule} schedule", f"{rate:.1f}",
                 ">= 40", f"{_met(rate >= 40)}; {rate / bullet:.0f}x PyBullet (>= 100x:"
                 f" {_met(rate / bullet >= 100)}); {rate / one[family, 'exact']:.2f}x exact")
    both, _ = _one_env(episodes, parallel_probes=True, schedule="fast")
    _row(rows, "env episodes/s, paper-mode objects, 1 env, fast, parallel_probes (both cores)",
         f"{both:.1f}", ">= 40", f"{_met(both >= 40)}; {both / one['train_paper', 'fast']:.2f}x"
         " the serial probes")
    for schedule in ("exact", "fast"):
        for kind, name in VEC_KINDS.items():
            rate = _episodes(_vec_env(kind, schedule), 2 * episodes)
            ratio = rate / one["train_paper", schedule]
            _row(rows, f"env episodes/s, paper-mode objects, {name}, {schedule} schedule",
                 f"{rate:.1f}", ">= 80 and >= 2.5x 1 env",
                 f"{_met(rate >= 80)}; {ratio:.2f}x 1 env ({_met(ratio >= 2.5)})")


def _label_s(alpha: float, repeats: int, spec: ObjectSpec = CUBE,
             settings=None) -> tuple[float, float]:
    """(wall, CPU) seconds of one oracle label of ``spec``, B = 1, median of ``repeats``."""
    lat = discretize(spec, alpha_m=alpha)
    be = ParticleBackend(1, settings=settings)
    min_grasp_force(be, spec, lattice=lat)
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        min_grasp_force(be, spec, lattice=lat)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus)


def fast_labels(rows: list[str], repeats: int) -> None:
    """Oracle labels (B = 1, serial) under the fast schedule's trial step beside the exact."""
    from softgrasp.envs.rig.probes import ProbeSettings
    from softgrasp.envs.schedule import apply_schedule

    fast = apply_schedule("fast", "particles", {}, ProbeSettings()).backend_kwargs["settings"]
    for spec, what in ((CUBE, f"k={K:g} cube"), (MATERIAL_CUBE, "200 kPa cube")):
        for alpha, n, limit in ((ALPHA_27, 27, 0.04), (ALPHA_125, 125, 0.3)):
            exact_s, _ = _label_s(alpha, repeats, spec)
            fast_s, _ = _label_s(alpha, repeats, spec, fast)
            _row(rows, f"oracle label, {n} particles, {what}, fast schedule", f"{fast_s:.3f} s",
                 f"<= {limit:g} s", f"{_met(fast_s <= limit)}; exact schedule {exact_s:.3f} s"
                 f" ({exact_s / fast_s:.2f}x)")


# --compare: what each row measures (a fresh process per measurement) and its target.
MEASURES = {
    "env1": ("env episodes/s, fresh objects, 1 env", ">= 40",
             lambda a: _one_env(a.episodes)),
    **{f"env8_{kind}": (f"env episodes/s, {name}", ">= 80",
                        lambda a, kind=kind: (_episodes(_vec_env(kind), 2 * a.episodes), None))
       for kind, name in VEC_KINDS.items()},
    "label27": ("oracle label, 27 particles, B=1 (s)", "", lambda a: _label_s(ALPHA_27, 3)),
    "label125": ("oracle label, 125 particles, B=1 (s)", "<= 0.3 s",
                 lambda a: _label_s(ALPHA_125, 3)),
}


def compare(rows: list[str], before: Path, rounds: int, episodes: int) -> None:
    """The before/after table (module docstring)."""
    got: dict[tuple[str, str], list[tuple[float, float | None]]] = {}
    for r in range(rounds):
        for key in MEASURES:
            order = [("before", str(before)), ("after", SRC)]
            for tag, src in order if r % 2 == 0 else order[::-1]:
                out = subprocess.run(
                    [sys.executable, __file__, "--measure", key, "--episodes", str(episodes)],
                    env={**os.environ, "BENCH_SPEED_SRC": src}, check=True,
                    capture_output=True, text=True).stdout
                got.setdefault((key, tag), []).append(tuple(json.loads(out.splitlines()[-1])))
                print(f"round {r}: {key} {tag} {got[(key, tag)][-1]}", file=sys.stderr)
    rows[:] = ["| measure | before (wall) | after (wall) | speed-up (wall) | before (CPU) |"
               " after (CPU) | target |", "|---|---|---|---|---|---|---|"]
    for key, (what, target, _) in MEASURES.items():
        med = {tag: [statistics.median(v[i] for v in got[(key, tag)]) if got[(key, tag)][0][i]
                     is not None else None for i in (0, 1)] for tag in ("before", "after")}
        label = key.startswith("label")
        ratio = med["before"][0] / med["after"][0] if label else med["after"][0] / med["before"][0]
        fmt = (lambda v: "" if v is None else f"{v:.2f}") if label else (
            lambda v: "" if v is None else f"{v:.1f}")
        rows.append(f"| {what} | {fmt(med['before'][0])} | {fmt(med['after'][0])} |"
                    f" {ratio:.2f}x faster | {fmt(med['before'][1])} | {fmt(med['after'][1])} |"
                    f" {target} |")
        print(rows[-1], flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo rows")
    p.add_argument("--skip", default="", help="comma list of springs,trials,env to skip")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--compare", type=Path, default=None, metavar="DIR",
                   help="before/after table against the checkout in DIR")
    p.add_argument("--rounds", type=int, default=3, help="--compare: rounds (medians)")
    p.add_argument("--measure", choices=sorted(MEASURES), help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.measure:  # one measurement for --compare, in this process: print it
        print(json.dumps(MEASURES[args.measure][2](args)))
        return
    skip = set(filter(None, args.skip.split(",")))
    if args.compare:
        skip = {"springs", "trials", "env"}
    rows = ["| measure | value | target | note |", "|---|---|---|---|"]
    # Said before any measurement: the MuJoCo rows come minutes into the trials.
    why = None if args.no_mujoco or "trials" in skip else missing_extra(
        "mujoco", "mujoco", "the MuJoCo flexcomp rows")
    if why:
        print(f"MuJoCo rows skipped: {why}", file=sys.stderr, flush=True)
        rows.append(f"| MuJoCo flexcomp rows | skipped | | {why} |")
    print("\n".join(rows), flush=True)
    if args.compare:
        compare(rows, args.compare, args.rounds, args.episodes)
    if "springs" not in skip:
        springs(rows, args.repeats)
    if "trials" not in skip:
        trials_and_labels(rows, args.repeats, not args.no_mujoco and why is None)
        fast_labels(rows, args.repeats)
    if "env" not in skip:
        env_rates(rows, args.episodes)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
