"""Human-driver models (``ecotai.drivers``): resolution per seed and bit-identical oracle leads in SUMO."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ecotai.config import check_range
from ecotai.drivers import KRAUSS, human_driver, ngsim_idm_table, with_human_model
from ecotai.errors import ConfigError
from ecotai.scenario import HUMAN_MODELS, DriverModel, load_scenario

MINI = Path(__file__).parent / "data" / "scenario_mini.toml"


@pytest.fixture(scope="module")
def scen():
    return load_scenario(MINI)


def _meta(name):
    return next(f.metadata for f in dataclasses.fields(DriverModel) if f.name == name)


def test_ngsim_calibration_table_is_complete_and_in_range():
    tab = ngsim_idm_table()
    assert len(tab["a_mps2"]) == 302
    for col, field in (("a_mps2", "accel_mps2"), ("b_mps2", "decel_mps2"), ("tau_s", "tau_s"), ("s0_m", "min_gap_m")):
        assert all(check_range(float(v), _meta(field)) for v in tab[col]), col
    assert np.median(tab["rmse_spacing_m"]) < 4.0  # the fits follow the measured spacing


def test_models_resolve_per_seed(scen):
    assert human_driver(scen) == scen.lead.driver  # idm: the scenario's driver as given
    noisy = human_driver(with_human_model(scen, "idm-noise"))
    assert noisy.accel_noise_std_mps2 > 0 and noisy.model == "IDM"
    tab = ngsim_idm_table()
    drawn = set()
    for seed in range(20):
        s = dataclasses.replace(with_human_model(scen, "idm-sampled"), seed=seed)
        d = human_driver(s)
        assert d == human_driver(s)  # deterministic per seed
        rows = np.stack([tab["a_mps2"], tab["b_mps2"], tab["tau_s"], tab["s0_m"]], axis=1)
        hit = np.nonzero((rows == (d.accel_mps2, d.decel_mps2, d.tau_s, d.min_gap_m)).all(axis=1))[0]
        assert len(hit) >= 1  # one calibrated NGSIM driver's parameters
        drawn.add(int(hit[0]))
        kr = human_driver(dataclasses.replace(with_human_model(scen, "krauss"), seed=seed))
        assert kr.model == "Krauss" and kr.sigma == 0.5 and 0.8 <= kr.speed_factor <= 1.2
        assert dataclasses.replace(kr, speed_factor=1.0, length_m=KRAUSS.length_m) == KRAUSS
    assert len(drawn) >= 15  # one NGSIM driver per seed, not one for all


def test_unknown_model_is_a_config_error(scen):
    with pytest.raises(ConfigError, match="human-driver model"):
        with_human_model(scen, "wiedemann")


@pytest.mark.sumo
@pytest.mark.parametrize("model", ["krauss", "idm-noise"])
def test_noisy_lead_is_bit_identical_to_its_oracle(scen, model):
    """The lead's dawdling / acceleration noise come from its own stream, so the baseline ego (drawing its own
    noise behind it) cannot change it: the closed-loop lead equals ``lead_trajectory`` exactly."""
    from ecotai.controllers import make_controller
    from ecotai.sim import build_network, lead_trajectory, run_simulation

    s = with_human_model(scen, model)
    net = build_network(s)
    t, x, v = lead_trajectory(s, 0, network=net)
    res = run_simulation(s, make_controller("baseline"), 0, network=net)
    tt, lp = res.trace["time_s"], res.trace["lead_position_m"]
    m = ~np.isnan(lp)
    assert m.sum() > 500
    idx = np.searchsorted(t, tt[m] - 1e-6)
    np.testing.assert_array_equal(x[idx], lp[m])
    assert res.summary["driver"] == model and res.summary["collisions"] == 0
    # and the noise is there: the lead differs from the noiseless model's
    quiet = human_driver(s)
    quiet = dataclasses.replace(quiet, sigma=0.0, accel_noise_std_mps2=0.0)
    s_quiet = dataclasses.replace(s, lead=dataclasses.replace(s.lead, human_model="idm", driver=quiet), seed=s.seed)
    _, _, v_quiet = lead_trajectory(s_quiet, 0, network=net)
    n = min(len(v), len(v_quiet))
    assert np.abs(v[:n] - v_quiet[:n]).max() > 0.5


def test_cli_rejects_an_unknown_driver():
    from click.testing import CliRunner
    from ecotai.cli.main import cli

    r = CliRunner().invoke(cli, ["simulate", "--scenario", str(MINI), "--controller", "baseline", "--driver", "x",
                                 "--no-record", "--json"])
    assert r.exit_code == 2 and "Error:" in r.output and "human-driver model" in r.output
    assert set(HUMAN_MODELS) == {"idm", "idm-noise", "idm-sampled", "krauss"}


def test_scenario_lead_section_names_the_model(tmp_path):
    text = MINI.read_text().replace("[lead.driver]", '[lead]\nhuman_model = "krauss"\n[lead.driver]')
    p = tmp_path / "k.toml"
    p.write_text(text)
    s = load_scenario(p)
    assert s.lead.human_model == "krauss" and human_driver(s).model == "Krauss"
    p.write_text(text.replace('"krauss"', '"gipps"'))
    with pytest.raises(ConfigError, match="lead.human_model"):
        load_scenario(p)
