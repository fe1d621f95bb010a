"""simulate(method="auto") and integrator.method = "auto" (issue 18: "switch to the implicit method when
asked to choose automatically"): RK4 where its step is stable on the model's highest mode, else the
implicit method, with the same bits as that method asked for by name."""

import copy
import tomllib

import numpy as np
import pytest

import flexspace
from flexspace.io import scenario
from flexspace.model import preset_path
from flexspace.simulation.assumptions import RK4_STABILITY, STEP_MARGIN, highest_frequency

TORQUES = np.array([100.0, 100.0, 100.0, 1.0, 1.0, 0.1])


def paper(modes):
    d = copy.deepcopy(tomllib.loads(preset_path("paper").read_text()))
    for b in d["bodies"]:
        if b["type"] == "beam":
            b.update(modes_y=modes, modes_z=modes)
    return flexspace.robot_from_dict(d, f"paper, {modes} modes")


@pytest.mark.parametrize("modes,chosen", [(1, "rk4"), (12, "implicit")])
def test_auto_runs_the_method_the_step_allows_bit_for_bit(modes, chosen):
    r = paper(modes)
    u = r.joint_actuation() @ TORQUES
    w = highest_frequency(r)
    assert (1e-3 * w <= STEP_MARGIN * RK4_STABILITY) == (chosen == "rk4")  # the two cases are on either side
    a = flexspace.simulate(r, 0.02, inputs=u, dt=1e-3, method="auto", friction="off")
    b = flexspace.simulate(r, 0.02, inputs=u, dt=1e-3, method=chosen, friction="off")
    assert a.ok and a.stats["method"] == chosen and np.array_equal(a.q, b.q)
    assert f"dt omega_max = {1e-3 * w:.3g}" in a.stats["method_choice"]
    assert not a.warnings  # the RK4 step warning never comes: auto did not run RK4 beyond its limit


def test_auto_reads_only_the_options_both_methods_read():
    r = paper(1)
    for key, value in (("rho_inf", 0.5), ("kink_substeps", 2), ("newton_tol", 1e-8)):
        with pytest.raises(flexspace.ModelError, match=f"^{key}: not used by method 'auto'"):
            flexspace.simulate(r, 0.01, dt=1e-3, method="auto", **{key: value})


def test_auto_check_only_checks_for_both_methods():
    r = paper(1)
    assert flexspace.simulate(r, 0.01, dt=1e-3, method="auto", check_only=True) is None
    with pytest.raises(flexspace.ModelError, match="^sample_dt"):
        flexspace.simulate(r, 0.01, dt=1e-3, sample_dt=1.5e-3, method="auto", check_only=True)


def test_auto_in_a_scenario_file(tmp_path):
    data = tomllib.loads(scenario.scenario_path("paper-4.1-verification").read_text())
    data.update(duration=0.02, variants=[])
    data["integrator"] = {"method": "auto", "dt": 1e-3, "sample_dt": 1e-3}
    sc = scenario.scenario_from_dict(data, "s.toml", base_dir=tmp_path)
    run = scenario.run_variant(sc)
    assert run.result.ok and run.result.stats["method"] == "rk4"
    data["integrator"]["rho_inf"] = 0.5
    with pytest.raises(flexspace.ModelError, match="rho_inf"):
        scenario.scenario_from_dict(data, "s.toml", base_dir=tmp_path)
