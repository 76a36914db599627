"""Study configuration: defaults are the paper's study; every bad key is caught early."""
from __future__ import annotations

import tomllib

import pytest

from orchestrator.study import config
from orchestrator import design


def test_default_config_is_the_papers_study():
    c = config.load(None)
    assert c["study"]["budget"] == 640 and c["study"]["trials"] == 1
    assert c["study"]["weightings"] == [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
    assert c["study"]["optimizers"] == ["ccd", "gps", "nms", "asa", "cma", "pso", "firefly"]
    assert c["evaluation"]["seeds"] == list(range(1, 21))
    assert c["optimizers"]["gps"]["step"] == design.PAPER_STEP.tolist()
    assert c["optimizers"]["asa"]["t0"] == 1000.0 and c["optimizers"]["asa"]["nt"] == 2
    assert c["optimizers"]["cma"]["sigma"] == 0.8
    assert c["optimizers"]["ccd"]["s"] == 0.2 and c["optimizers"]["ccd"]["k"] == 2.0
    assert len(config.runs_of(c)) == 21


def test_resolved_config_round_trips_through_toml():
    c = config.load(None, {"study.trials": 3, "evaluation.seeds": "1-5"})
    assert c["evaluation"]["seeds"] == [1, 2, 3, 4, 5]
    assert config.resolve(tomllib.loads(config.to_toml(c))) == c


def test_trials_get_their_own_recorded_seeds():
    c = config.load(None, {"study.trials": 3, "study.seed": 10, "study.optimizers": ["gps"],
                           "study.weightings": [[0.5, 0.5]]})
    specs = config.runs_of(c)
    assert [(s.run_id, s.random_seed) for s in specs] == [("gps_w0.5-0.5_t0", 10), ("gps_w0.5-0.5_t1", 11),
                                                   ("gps_w0.5-0.5_t2", 12)]


def test_file_overrides_defaults(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text('[study]\nbudget = 30\nname = "small"\n[optimizers.cma]\nsigma = 0.5\n'
                    '[evaluation]\nseeds = [1, 2]\nrtol = 1e-4\n')
    c = config.load(path)
    assert c["study"]["budget"] == 30 and c["optimizers"]["cma"]["sigma"] == 0.5
    assert config.settings_of(c).seeds == (1, 2) and config.settings_of(c).solver.rtol == 1e-4


@pytest.mark.parametrize("text, message", [
    ("[study]\nbudgett = 5\n", "unknown key 'study.budgett'; the keys of [study] are name"),
    ("[studdy]\nbudget = 5\n", "unknown section [studdy]"),
    ("[study]\nbudget = '640'\n", "study.budget must be an integer, got '640'"),
    ("[study]\nbudget = 0\n", "study.budget must be >= 1"),
    ("[study]\nweightings = [[1.0]]\n", "study.weightings[0] must be a pair"),
    ("[study]\nweightings = [[-1.0, 2.0]]\n", "study.weightings[0][0] must be >= 0"),
    ("[study]\nweightings = [[0.0, 0.0]]\n", "at least one weight must be > 0"),
    ("[study]\nweightings = [[0.6, 0.6]]\n", "study.weightings[0] = [0.6, 0.6] sums to 1.2; the weights of a "
                                           "weighting are shares and sum to 1: write [0.5, 0.5]"),
    ("[study]\nweightings = [[1.0, 0.0], [0.2, 0.3]]\n", "study.weightings[1] = [0.2, 0.3] sums to 0.5"),
    ("[study]\noptimizers = ['gps', 'bfgs']\n", "'bfgs' is not allowed; choose one of ccd"),
    ("[evaluation]\nrtol = 2.0\n", "evaluation.rtol must be <= 1"),
    ("[evaluation]\nstart_mode = 'flying'\n", "'flying' is not allowed; choose one of equilibrium, unloaded"),
    ("[evaluation]\nseeds = '5-1'\n", "is not a seed list"),
    ("[model]\nm1 = -50.0\n", "model.m1 must be > 0"),
    ("[optimizers.gps]\nreduktion = 0.5\n", "[optimizers.gps]: "),
    ("[optimizers.cma]\nsigma = 'big'\n", "[optimizers.cma]: sigma must be a positive finite number, got 'big'"),
    ("[optimizers.cma]\nsigma = -0.8\n", "[optimizers.cma]: sigma must be a positive finite number, got -0.8"),
    ("[optimizers.asa]\nt0 = 'hot'\n", "[optimizers.asa]: t0 must be a positive number or one of spread, got 'hot'"),
    ("[optimizers.asa]\nc = [2.0, 2.0]\n", "[optimizers.asa]: c must be a positive number or 8 positive numbers"),
    ("[optimizers.nms]\ninitial_simplex = [[1.0, 2.0]]\n", "[optimizers.nms]: initial_simplex must be a finite (9, 8) array"),
    ("[optimizers]\nhyperparameters = 'best'\n", "optimizers.hyperparameters = 'best' is not a preset; choose one of paper, tuned"),
    ("[optimizers.bfgs]\nx = 1\n", "unknown optimizer section [optimizers.bfgs]"),
    ("[study]\nstart = [6, 20, 1, 1, 1, 1, 2, 2]\n", "study.start: v_cross_C = 2 must be < 0"),
    ("[constraints]\nzeta_min = 2.0\n", "zeta_min must be below constraints.zeta_max"),
    ("[terrain]\ntable_step = 1.5e-4\n", "whole multiple"),
    ("[constraints]\nbounds.k9 = [1.0, 2.0]\n", "constraints.bounds.k9: unknown parameter 'k9'"),
    ("[constraints]\nbounds.k2 = [150.0, 40.0]\n", "constraints.bounds.k2 = [150.0, 40.0]: lo must be below hi"),
    ("[constraints]\nbounds.k2 = 40.0\n", "constraints.bounds.k2 must be a pair [lo, hi] in kN/m"),
    ("[constraints]\nbounds.k2 = [-5, 131]\n", "constraints.bounds.k2 = [-5, 131]: k2 must be > 0 (a design "
                                              "with k2 <= 0 is unphysical), so lo must be > 0"),
    ("[plausibility]\nbounds.b_RL = [0.0, 1.0]\n", "plausibility.bounds.b_RL = [0, 1]: b_RL must be > 0"),
    ("[constraints]\nbounds.v_cross_C = [-3.0, 0.5]\n", "constraints.bounds.v_cross_C = [-3, 0.5]: v_cross_C "
                                                        "must be < 0 (a design with v_cross_C >= 0 is unphysical), "
                                                        "so hi must be < 0"),
    ("[constraints]\nbounds = [40.0, 150.0]\n", "constraints.bounds must be a table of parameter = [lo, hi]"),
    ("[constraints]\nmax_rim_strikes = -1\n", "constraints.max_rim_strikes must be >= 0, got -1"),
    ("[constraints]\nmax_tire_compression_percent = nan\n", "constraints.max_tire_compression_percent must be finite"),
    ("[constraints]\nsag_percent = [35.0, 25.0]\n", "constraints.sag_percent = [35.0, 25.0]: lo must be below hi"),
    ("[constraints]\nsag_percent = [25.0, 135.0]\n", "constraints.sag_percent[1] must be <= 100"),
    ("[constraints]\nmax_sag = 35.0\n", "unknown key 'constraints.max_sag'"),
    ("[plausibility]\nmax_rim_time_percent = -0.5\n", "plausibility.max_rim_time_percent must be >= 0"),
    ("[study\n", "is not valid TOML"),
])
def test_config_errors_name_the_key_and_what_is_allowed(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(config.ConfigError) as error:
        config.load(path)
    assert message in str(error.value)


def test_missing_config_file():
    with pytest.raises(config.ConfigError, match="does not exist"):
        config.load("/nonexistent/study.toml")


def test_no_constraint_limits_by_default_and_plausibility_rules_always():
    settings = config.settings_of(config.load(None))
    assert not settings.constraint_limits.any
    assert settings.plausibility.max_tire_compression_percent == 100.0
    assert dict((n, (lo, hi)) for n, lo, hi in settings.plausibility.bounds).keys() == set(design.NAMES)


def test_constraint_limits_are_read_and_plausibility_bounds_given_replace_only_theirs(tmp_path):
    path = tmp_path / "limits.toml"
    path.write_text("[constraints]\nbounds.k2 = [60.0, 150.0]\nsag_percent = [25, 35]\nmax_rim_strikes = 0\n"
                    "[plausibility]\nbounds.k1 = [2.0, 50.0]\n")
    c = config.load(path)
    settings = config.settings_of(c)
    assert settings.constraint_limits.bounds == (("k2", 60.0, 150.0),)
    assert settings.constraint_limits.sag_percent == (25.0, 35.0)
    assert settings.constraint_limits.max_rim_strikes == 0.0
    plausible = {n: (lo, hi) for n, lo, hi in settings.plausibility.bounds}
    assert plausible["k1"] == (2.0, 50.0)
    assert plausible["k2"] == config.limits.PLAUSIBLE.bounds[1][1:]
    assert config.resolve(tomllib.loads(config.to_toml(c))) == c


def test_the_paper_preset_asks_what_the_paper_study_asked():
    """The first 100 calls of every run of a paper study made before the presets existed: fed
    its saved scores, each default search asks for the saved points again (to round-off: a
    fresh machine's LAPACK may differ in the last bits of CMA-ES's eigendecomposition)."""
    import numpy as np
    import pandas as pd
    from pathlib import Path

    saved = pd.read_csv(Path(__file__).parent / "data" / "paper_study_asks.csv")
    c = config.load(None)
    assert c["optimizers"]["hyperparameters"] == "paper" and config.search_space(c) is None
    specs = config.runs_of(c)
    assert {s.run_id for s in specs} == set(saved["run_id"])
    for spec in specs:
        rows = saved[saved["run_id"] == spec.run_id].sort_values("call")
        points, scores = rows[list(design.NAMES)].to_numpy(), rows["score"].to_numpy()
        search, told = config.search_of(c, spec), 0
        while told < len(rows) and (batch := search.ask()) is not None:
            k = min(len(batch), len(rows) - told)
            assert np.allclose(batch[:k], points[told:told + k], rtol=1e-9, atol=1e-12), spec.run_id
            if k < len(batch):
                break
            search.tell(scores[told:told + k])
            told += k
        assert told >= len(rows) - 20, spec.run_id     # a last batch may straddle call 100


def test_tuned_preset_resolves_to_values_in_the_normalized_space():
    c = config.load(None, {"optimizers.hyperparameters": "tuned"})
    space = config.search_space(c)
    assert space.unit == 1.0 and space.scale.tolist() == design.PAPER_STEP.tolist()
    assert c["optimizers"]["asa"]["t0"] == "spread" and c["optimizers"]["gps"]["step"] == 1.0
    assert c["optimizers"]["cma"]["constants"] == "hansen2016"
    assert config.resolve(tomllib.loads(config.to_toml(c))) == c
    assert config.fingerprint(c) != config.fingerprint(config.load(None))
    # a table still overrides the preset, in the space's units
    c = config.load(None, {"optimizers.hyperparameters": "tuned", "optimizers.gps": {"step": 0.5}})
    assert c["optimizers"]["gps"]["step"] == 0.5 and c["optimizers"]["gps"]["reduction"] == 0.5


def test_tuned_preset_maps_the_constraint_bounds_to_the_unit_box():
    c = config.load(None, {"optimizers.hyperparameters": "tuned",
                           "constraints.bounds": {"k2": [46.0, 131.0], "k1": [2.5, 45.0]}})
    space = config.search_space(c)
    assert space.unit == 0.2
    assert space.to_design([0.0] * 8)[:2].tolist() == [2.5, 46.0]
    assert space.to_design([1.0] * 8)[:2].tolist() == [45.0, 131.0]
    assert space.to_design([0.2] * 8)[2:].tolist() == pytest.approx(design.PAPER_STEP[2:].tolist())
    assert c["optimizers"]["cma"]["sigma"] == pytest.approx(0.16)


def test_vector_and_matrix_hyperparameters_are_settable(tmp_path):
    """ASA's per-coordinate Corana factors and an explicit NMS start simplex, from TOML to the
    searches' first asks."""
    import numpy as np
    simplex = [(design.DEFAULT + 0.1 * np.eye(9, 8, -1)[i]).tolist() for i in range(9)]  # x0, x0 + 0.1 e_i
    path = tmp_path / "vectors.toml"
    path.write_text("[optimizers.asa]\nc = [2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.5]\n"
                    f"[optimizers.nms]\ninitial_simplex = {simplex!r}\n")
    c = config.load(path)
    assert config.resolve(tomllib.loads(config.to_toml(c))) == c
    assert c["optimizers"]["asa"]["c"][6] == 0.5
    nms = next(s for s in config.runs_of(c) if s.optimizer == "nms")
    assert np.array_equal(config.search_of(c, nms).ask(), simplex)


def test_a_saved_study_keeps_weightings_and_bounds_that_newer_rules_refuse(tmp_path):
    """The shares and sign rules are for new studies: a study saved before them opens as it ran."""
    path = tmp_path / "config.toml"
    path.write_text("[study]\nweightings = [[0.6, 0.6]]\n[constraints]\nbounds.k2 = [-5.0, 131.0]\n")
    saved = config.load_saved(path)
    assert saved["study"]["weightings"] == [[0.6, 0.6]] and saved["constraints"]["bounds"]["k2"] == [-5.0, 131.0]
    assert config.load(None, {"study.weightings": [[0.25, 0.75], [0.1, 0.9]]})["study"]["weightings"][1] == [0.1, 0.9]
