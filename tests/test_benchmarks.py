"""The benchmarks behave: each answers --help without measuring, and a missing optional
extra is one line at the start (bench_mujoco.py, bench_ray.py stop; bench_speed.py skips its
MuJoCo rows with a note) rather than a crash after minutes of measurement."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted((ROOT / "benchmarks").glob("bench_*.py"))
# The slowest --help imports torch and SB3 (about 7 s alone on two cores).
HELP_TIMEOUT_S = 120.0
# The benchmarks with an optional extra: the module each needs and that extra's name.
EXTRAS = {"bench_mujoco.py": ("mujoco", "mujoco"), "bench_ray.py": ("ray", "ray"),
          "bench_fem_d.py": ("skfem", "fem"), "bench_regions.py": ("skfem", "fem")}
# Runs a benchmark as ``python benchmarks/NAME`` would, with one module made unimportable.
_WITHOUT = textwrap.dedent(
    """
    import runpy, sys
    sys.modules[sys.argv[1]] = None  # as if the extra were not installed
    path = sys.argv[2]
    sys.path.insert(0, str(__import__("pathlib").Path(path).parent))
    sys.argv = [path, *sys.argv[3:]]
    runpy.run_path(path, run_name="__main__")
    """
)


def _help_ok(name: str, proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 0, (name, proc.stderr[-2000:])
    # argparse's help first: nothing was measured and printed before it.
    assert proc.stdout.startswith("usage: "), (name, proc.stdout[:500])


@pytest.mark.parametrize("name", ["bench_mujoco.py", "bench_ray.py", "bench_speed.py"])
def test_the_benchmarks_with_an_extra_answer_help_without_it(name, tmp_path):
    module = EXTRAS.get(name, ("mujoco", "mujoco"))[0]
    proc = subprocess.run([sys.executable, "-c", _WITHOUT, module,
                           str(ROOT / "benchmarks" / name), "--help"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=HELP_TIMEOUT_S)
    _help_ok(name, proc)


@pytest.mark.parametrize("name", sorted(EXTRAS))
def test_a_missing_extra_is_one_line_and_no_measurement(name, tmp_path):
    module, extra = EXTRAS[name]
    proc = subprocess.run([sys.executable, "-c", _WITHOUT, module,
                           str(ROOT / "benchmarks" / name)], cwd=ROOT,
                          capture_output=True, text=True, timeout=HELP_TIMEOUT_S)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"pip install -e '.[{extra}]'" in lines[0], proc.stderr


_SPEED_WITHOUT_MUJOCO = textwrap.dedent(
    """
    import json, sys
    sys.modules["mujoco"] = None
    sys.path.insert(0, sys.argv[1])
    import bench_speed
    calls = []
    # Every measurement replaced by a note of its call: what runs, in which order.
    bench_speed.springs = lambda rows, repeats: calls.append("springs")
    bench_speed.env_rates = lambda rows, episodes: calls.append("env")
    bench_speed.trials_and_labels = lambda rows, repeats, mujoco: calls.append(
        f"trials, mujoco={mujoco}")
    sys.argv = ["bench_speed.py", "--out", sys.argv[2]]
    bench_speed.main()
    print(json.dumps(calls))
    """
)


@pytest.mark.slow
def test_bench_speed_without_mujoco_says_so_first_and_skips_its_rows(tmp_path):
    out = tmp_path / "speed.txt"
    proc = subprocess.run([sys.executable, "-c", _SPEED_WITHOUT_MUJOCO,
                           str(ROOT / "benchmarks"), str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=HELP_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr[-2000:]
    note = proc.stderr.strip().splitlines()
    assert len(note) == 1 and note[0].startswith("MuJoCo rows skipped:"), proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == (
        '["springs", "trials, mujoco=False", "env"]')
    assert "| MuJoCo flexcomp rows | skipped |" in out.read_text()


@pytest.mark.slow
def test_every_benchmark_answers_help_without_measuring(tmp_path):
    # All at once: each --help is mostly its imports, so they share the cores well.
    procs = {p.name: subprocess.Popen([sys.executable, str(p), "--help"], cwd=tmp_path,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True) for p in BENCHMARKS}
    deadline = time.monotonic() + HELP_TIMEOUT_S
    for name, proc in procs.items():
        try:
            stdout, stderr = proc.communicate(timeout=max(deadline - time.monotonic(), 1.0))
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
            pytest.fail(f"{name} --help did not end within {HELP_TIMEOUT_S:.0f} s")
        _help_ok(name, subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr))
    assert len(procs) == len(BENCHMARKS) > 20
