"""tools/calibrate.py: the consistency arithmetic and the table it writes (no flights)."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("calibrate", REPO / "tools" / "calibrate.py")
calibrate = importlib.util.module_from_spec(spec)
spec.loader.exec_module(calibrate)


def test_final_acceleration_bound_by_hand():
    # a_f = (T/W0) g0 / J > g0 / J: 1 / 0.08677 = 11.5247
    text = " ".join(calibrate.consistency())
    assert "11.52 g" in text and "31,081 slug" in text  # 1e6 lbf / 32.174 ft/s^2 = 31,081 slug
    assert math.isclose(1 / 0.08677, 11.5247, rel_tol=1e-4)


def test_table_lists_every_statement_with_residual():
    names = list(calibrate.TARGETS) + list(calibrate.REPORTED)
    m = {k: 1.0 for k in names}
    result = {"design": [{"point": {k: 1.0 for k in calibrate.UNKNOWNS}, "measures": m}],
              "fitted": {k: 2.0 for k in calibrate.UNKNOWNS},
              "sensitivity_per_step": {k: {t: 0.01 for t in calibrate.TARGETS} for k in calibrate.UNKNOWNS},
              "verified": {"measures": {**m, "payload_ratio": 0.08677}}}
    text = calibrate.table(result)
    assert text.count("\n| ") >= len(names) + len(calibrate.UNKNOWNS) * 2
    assert "| payload ratio m_p/m0 flown (alpha = 2 deg, at V_i = V_f) | 0.08677 | 1.00000 | 0.08677 | +0.0 % | yes |" in text
