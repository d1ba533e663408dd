"""``import softgrasp.envs`` leaves every loaded BLAS on one thread, unless told otherwise."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from softgrasp.envs.util.blas import BLAS_THREADS_VAR, blas_threads_setting

ROOT = Path(__file__).resolve().parents[1]
PROBE = ("import json, softgrasp.envs; from threadpoolctl import threadpool_info;"
         " print(json.dumps([i['num_threads'] for i in threadpool_info()"
         " if i['user_api'] == 'blas']))")


def _blas_threads(**env: str) -> list[int]:
    # OpenBLAS starts two threads here whatever the core count, so "keep" is seen to keep.
    full = {k: v for k, v in os.environ.items() if k != BLAS_THREADS_VAR}
    full.update(OPENBLAS_NUM_THREADS="2", **env)
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, env=full, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_importing_envs_pins_every_blas_to_one_thread():
    threads = _blas_threads()
    assert len(threads) >= 2  # numpy's and scipy's OpenBLAS
    assert set(threads) == {1}


def test_the_variable_sets_another_count_or_keeps_blas_as_it_was():
    assert set(_blas_threads(**{BLAS_THREADS_VAR: "keep"})) == {2}
    assert set(_blas_threads(**{BLAS_THREADS_VAR: "3"})) == {3}


@pytest.mark.parametrize("raw", ["0", "-1", "two", ""])
def test_a_bad_value_names_the_variable(raw):
    with pytest.raises(ValueError, match=BLAS_THREADS_VAR):
        blas_threads_setting({BLAS_THREADS_VAR: raw})
    assert blas_threads_setting({}) == 1
