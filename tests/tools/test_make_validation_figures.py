"""tools/make_validation_figures.py --quick writes every validation figure as a real PNG, a
README.md that lists them all and validation.json with the checked numbers, atomically (no
temporary files left behind); every checked number lies within its documented band."""

from __future__ import annotations

import json

from tests.helpers.tool_scripts import load_tool

PNG_MAGIC = b"\x89PNG"
CHECKED = {  # figure -> the numbers it must check against a reference (at least these)
    "apc17x12_ct_cp.png": {"static_figure_of_merit"},
    "hover_point.png": {"thrust_N", "power_W", "figure_of_merit", "throttle_for_half_weight"},
    "glauert_slipstream.png": {"disc_loading_Pa"},
    "flat_wing_lift_slope.png": {"slope_AR6.48_per_rad", "slope_AR20_per_rad"},
    "table3_grid_convergence.png": {"Fz_inviscid_lb_medium", "Fz_viscous_lb_medium"},
    "fig19_generic_twing.png": {"CL_alpha0"},
    "hover_spanwise_lift.png": {"onset_outside_min_deg", "onset_inboard_lobe_min_deg",
                                "onset_inboard_lobe_max_deg"},
}
EXPECTED = ("apc17x12_ct_cp.png", "hover_point.png", "glauert_slipstream.png",
            "flat_wing_lift_slope.png", "table3_grid_convergence.png",
            "fig19_generic_twing.png", "hover_spanwise_lift.png")


def test_quick_run_writes_every_figure_and_the_index(tmp_path):
    script = load_tool("make_validation_figures")
    assert tuple(name for name, _ in script.FIGURES) == EXPECTED
    assert script.main(["--quick", "--out", str(tmp_path)]) == 0  # 1 if a check fails
    readme = (tmp_path / "README.md").read_text()
    for name in EXPECTED:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG_MAGIC), name
        assert len(data) > 10_000, (name, len(data))
        assert f"({name})" in readme, name  # linked from the index
    assert "make_validation_figures.py --quick" in readme
    assert "paper" in readme and " vs " in readme  # ours vs reference numbers
    numbers = json.loads((tmp_path / "validation.json").read_text())
    assert numbers["quick"] is True and set(numbers["figures"]) == set(EXPECTED)
    for name, wanted in CHECKED.items():
        checks = numbers["figures"][name]
        assert wanted <= set(checks), (name, set(checks))
        for key, c in checks.items():
            assert c["low"] <= c["reference"] <= c["high"] and c["source"], (name, key)
            assert c["low"] <= c["value"] <= c["high"], (name, key, c)
            assert c["passed"] is True and f"check `{key}`: " in readme
    assert numbers["passed"] is True
    leftovers = sorted(p.name for p in tmp_path.iterdir()
                       if p.name.endswith(".tmp") or p.name.startswith("."))
    assert not leftovers, leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*EXPECTED, "README.md",
                                                                 "validation.json"])


def test_a_number_outside_its_band_fails_the_check():
    script = load_tool("make_validation_figures")
    ok = script._rel(101.0, 100.0, 0.03, "test")
    off = script._rel(104.0, 100.0, 0.03, "test")
    neg = script._rel(-31.0, -30.0, 0.05, "test")  # a negative reference: band sorted
    assert ok.passed and not off.passed and neg.passed and neg.low < neg.high
    assert not script._abs(0.81, 0.75, 0.05, "test").passed
