"""tools/compare_metrics.py: a refactor's drift check reports what moved and ignores timings."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

TOOL = Path(__file__).resolve().parents[1] / "tools" / "compare_metrics.py"
_spec = importlib.util.spec_from_file_location("compare_metrics", TOOL)
assert _spec is not None and _spec.loader is not None
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)


def _write(tmp_path: Path, name: str, tree: dict) -> str:
    path = tmp_path / name
    path.write_text(json.dumps(tree))
    return str(path)


def test_a_moved_metric_is_reported_and_timings_are_not(tmp_path):
    old = {"runs": [{"tracking_error_max_m": 1e-4, "compute_time_median_s": 1e-6, "status": "ok"}]}
    same = {"runs": [{"tracking_error_max_m": 1e-4, "compute_time_median_s": 9e-6, "status": "ok"}]}
    moved = {"runs": [{"tracking_error_max_m": 1e-4 * (1 + 1e-10), "compute_time_median_s": 1e-6,
                       "status": "ok"}]}  # fmt: skip
    a = _write(tmp_path, "a.json", old)
    assert tool.main([a, _write(tmp_path, "b.json", same)]) == 0
    assert tool.main([a, _write(tmp_path, "c.json", moved)]) == 1
    assert tool.main([a, _write(tmp_path, "c2.json", moved), "--rtol", "1e-9"]) == 0
    status = {"runs": [{"tracking_error_max_m": 1e-4, "compute_time_median_s": 1e-6,
                        "status": "diverged"}]}  # fmt: skip
    assert tool.main([a, _write(tmp_path, "d.json", status)]) == 1
