"""Monte Carlo pieces in-process: reproducible draws, unit conversion, the guidance's knowledge,
the confidence bounds (Clopper-Pearson, order statistics), the FMU reuse path (fmi2Reset)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import orchestrator
from boostsim import mission
from boostsim.montecarlo import dispersions, statistics as st
from fmus.common.units import FT, SLUG

DEFAULT = Path(__file__).resolve().parents[2] / "ssp" / "dispersions.toml"


@pytest.fixture(scope="module")
def built(build_dir: Path) -> Path:
    return build_dir


def load(ssp: Path, path: Path = DEFAULT) -> dispersions.DispersionSet:
    system = orchestrator.load(ssp)
    try:
        return dispersions.load(path, system, mission.used_parameters(system))
    finally:
        system.close()


def test_draws_depend_only_on_seed_and_run(built: Path):
    d = load(built / "BoostAscent.ssp")
    a = [d.draw(11, i) for i in range(5)]
    b = [d.draw(11, i) for i in reversed(range(5))][::-1]  # another order: same values
    assert a == b
    assert d.draw(11, 0) != d.draw(12, 0) and d.draw(11, 0) != d.draw(11, 1)
    # adding a dispersion leaves the others' draws alone
    text = DEFAULT.read_text() + '\n[alpha]\nvariables = ["Vehicle.alpha"]\nsigma3 = 0.1\nknown_to_guidance = true\n'
    extra = built / "extra.toml"
    extra.write_text(text)
    e = load(built / "BoostAscent.ssp", extra)
    assert {k: v for k, v in e.draw(11, 3).items() if "alpha" not in k} == a[3]


def test_units_modes_and_guidance_knowledge(built: Path):
    adaptive = load(built / "BoostAscent.ssp")
    fixed = load(built / "BoostAscent-CGuidance.ssp")
    m0 = next(e for e in adaptive.entries if e.name == "m0")
    assert m0.variables == ("Vehicle.m0", "Guidance.m0") and m0.factor == SLUG  # slug -> kg
    x = adaptive.draw(3, 4)
    assert x["Vehicle.m0"] == x["Guidance.m0"]
    assert x["Vehicle.m0"] == m0.nominal["Vehicle.m0"] + m0.draw(3, 4) * SLUG
    assert "Guidance.thrust" not in x  # the guidance is not told the truth-only values
    assert fixed.guidance_blind() == ["m0"] and adaptive.guidance_blind() == []
    y = fixed.draw(3, 4)  # the same truth for both guidance computers
    assert all(y[k] == x[k] for k in y)
    wind_alt = next(e for e in adaptive.entries if e.name == "wind_altitude")
    assert wind_alt.factor == FT and wind_alt.distribution == "uniform"


def test_truncated_normal_and_uniform_ranges(built: Path):
    d = load(built / "BoostAscent.ssp")
    thrust = next(e for e in d.entries if e.name == "thrust")
    z = np.array([thrust.draw(5, i) for i in range(3000)]) / (thrust.sigma3 / 3)
    assert np.abs(z).max() <= 3.0 and abs(z.mean()) < 0.1 and 0.9 < z.std() < 1.0  # truncation trims sigma
    alt = next(e for e in d.entries if e.name == "wind_altitude")
    u = np.array([alt.draw(5, i) for i in range(500)])
    assert u.min() >= -10_000 and u.max() <= 10_000 and np.ptp(u) > 18_000


def test_clopper_pearson_and_order_statistics():
    # no failure in n runs: the lower bound is (1 - c)^(1/n); 1705 runs show 99.865 % at 90 %
    assert st.clopper_pearson_lower(1705, 1705, 0.90) == pytest.approx(0.1 ** (1 / 1705))
    assert st.clopper_pearson_lower(1705, 1705, 0.90) >= st.P3SIGMA > st.clopper_pearson_lower(1704, 1704, 0.90)
    k, n = 95, 100
    lo = st.clopper_pearson_lower(k, n, 0.95)
    assert stats.binom.sf(k - 1, n, lo) == pytest.approx(0.05, rel=1e-6)  # P(X >= k | p_lo) = 1 - c
    assert st.runs_needed() == 1705
    assert st.order_statistic_rank(1705) == 1 and st.order_statistic_rank(1704) is None
    m = st.order_statistic_rank(5000)
    assert stats.binom.cdf(5000 - m, 5000, st.P3SIGMA) >= 0.9 > stats.binom.cdf(5000 - m - 1, 5000, st.P3SIGMA)
    b = st.bounds(np.arange(5000.0))
    assert b.upper == 5000 - m and b.lower == m - 1


@pytest.mark.parametrize("name", ["BoostAscent-CGuidance.ssp", "BoostAscent.ssp"])
def test_session_reuse_is_bit_identical_to_fresh_runs(built: Path, name: str):
    from orchestrator.session import Session

    ssp = built / name
    cases = [{"Vehicle.thrust": 4.3e6}, {}, {"Vehicle.density_scale": 1.05, "Vehicle.wind_speed": 20.0}]
    if name == "BoostAscent.ssp":  # the adaptive guidance: its re-planning depends on the m0 it is told
        cases = [{"Vehicle.thrust": 4.3e6, "Vehicle.m0": 2.9e5, "Guidance.m0": 2.9e5}, {}, cases[2]]
    fresh = [orchestrator.run(ssp, overrides=c, progress=False) for c in cases]
    with Session(ssp) as s:
        reused = [s.run(c) for c in cases]
        assert s.instantiations == 1 and s.resets == 2
        bad = s.run({"Vehicle.density_scale": 0.0})  # in range, refused by the FMU: the next run starts afresh
        assert not bad.ok and "density_scale" in bad.status
        again = s.run(cases[0])
        assert s.instantiations == 2
    for a, b in zip(fresh + [fresh[0]], reused + [again]):
        assert a.status == b.status == "ok" and a.stop_reason == b.stop_reason
        assert np.array_equal(a.time, b.time)
        assert a.signals.keys() == b.signals.keys()
        assert all(a.signals[k].dtype == b.signals[k].dtype and np.array_equal(a.signals[k], b.signals[k])
                   for k in a.signals)


def test_report_names_the_dispersion_file_relative_to_the_working_folder(tmp_path: Path, monkeypatch):
    from boostsim.montecarlo.report import _shown

    (tmp_path / "ssp").mkdir()
    inside = tmp_path / "ssp" / "dispersions.toml"
    monkeypatch.chdir(tmp_path)
    assert _shown(str(inside)) == "ssp/dispersions.toml"  # not this machine's absolute checkout path
    outside = tmp_path.parent / "elsewhere.toml"
    assert _shown(str(outside)) == str(outside)
