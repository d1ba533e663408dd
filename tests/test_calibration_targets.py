"""docs/calibration.md's generated block: targets met or not, and the reliability gaps."""

from __future__ import annotations

import json

from softgrasp.experiments.reporting import calibration_targets as ct
from tests.test_reliability_report import calibrated, quick


def _file(tmp_path, stem: str, results: dict):
    path = tmp_path / f"{stem}.json"
    path.write_text(json.dumps(results))
    return path


def test_targets_say_met_or_which_part_is_not(tmp_path):
    results = calibrated(quick())
    m = results["methods"]
    m["table_calibrated"].update(success_rate=0.99, median_excess_force=0.02)  # meets 98%/3%
    m["table_online"].update(success_rate=0.95, median_excess_force=0.02)      # misses success
    m["sb3_online"].update(success_rate=0.98, median_excess_force=0.09)        # misses excess
    text = "\n".join(ct.targets_table({"default": _file(tmp_path, "default", results)}))
    assert "| paper-force | table_calibrated | 99.0% | 2.0% |" in text
    rows = {line.split(" | ")[1]: line for line in text.splitlines()[2:]}
    assert rows["table_calibrated"].endswith("| met |")
    assert rows["table_online"].endswith("| not met: success |")
    assert rows["sb3_online"].endswith("| not met: excess |")
    crushy = calibrated(quick())
    crushy["methods"]["table_calibrated"].update(success_rate=0.99, median_excess_force=0.05,
                                                 crush_rate=0.02)
    text = "\n".join(ct.targets_table({"household": _file(tmp_path, "household", crushy)}))
    assert "crush ≤ 1.0%" in text and "not met: crush" in text


def test_deviation_table_signs_each_gap_and_judges_the_tolerance(tmp_path):
    text = "\n".join(ct.deviation_table({"default": _file(tmp_path, "default",
                                                            calibrated(quick()))}))
    rows = {line.split(" | ")[1]: line for line in text.splitlines()[2:]}
    # supervised: 80% -> 80.0 (+0.0), 85% -> 86 (+1.0), 90% -> 84 (-6.0), 95% -> 95 (+0.0)
    assert rows["supervised"].endswith("| +0.0 | +1.0 | -6.0 | +0.0 | no: -6.0 points at worst |")
    assert rows["table_interpolated"].endswith("| yes |")  # -1 at worst: within 3 points
    assert "99%" not in text.splitlines()[0]  # levels above 95% are not judged


def test_the_block_skips_files_without_calibration(tmp_path):
    plain = _file(tmp_path, "default", quick())
    text = ct.block([plain])
    assert text.startswith("<!-- results:calibration -->")
    assert "table_calibrated" not in text
