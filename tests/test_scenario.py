import pytest

from protocol.scenario import (
    PRESETS,
    PROFILE_VALUES,
    Scenario,
    ScenarioError,
    load_scenario,
    parameter_doc,
    parameter_names,
    parse_assignment,
    scenario_from_mapping,
)


def test_default_is_the_papers_experiment_two():
    s = Scenario()
    assert (s.arena_m, s.robots, s.resources, s.distribution, s.algorithm, s.preset) == (
        14.0,
        16,
        48,
        "random",
        "gcfa",
        "paper",
    )
    assert s.time_limit_s == 20_000
    assert s.grid_n == 14
    assert s.params.cpfa.p_switch_search == 0.765
    assert s.params.search.arrival_m == 0.224


def test_canonical_preset_swaps_the_cpfa_set_and_overrides_still_win():
    s = Scenario(preset="canonical")
    assert s.params.cpfa.p_give_up == 0.001 and s.params.cpfa.give_up_gate_s == 0.5
    assert s.params.cpfa.informed_turn == "spread"
    s2 = s.with_overrides(**{"cpfa.p_give_up": 0.01})
    assert s2.params.cpfa.p_give_up == 0.01


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("profile", sorted(PROFILE_VALUES))
def test_every_preset_follows_a_pheromone_after_a_give_up_as_the_reference_code_does(preset, profile):
    # CPFA-ARGoS's nest decision (CPFA/CPFA_controller.cpp:484-504) does not test the flag a
    # give-up clears before following a pheromone; every preset claims to be the reference
    s = Scenario(preset=preset).with_overrides(**{"world.profile": profile})
    assert s.params.cpfa.waypoint_after_give_up is True
    assert parameter_doc("cpfa.waypoint_after_give_up")[0] is True  # what `forage params` prints


def test_the_three_switch_names_are_settable():
    for text in ("search.arrival_m=0.05", "gcfa.spiral_give_up=false", "sensing.detect_while_travelling=true"):
        name, value = parse_assignment(text)
        s = Scenario().with_overrides(**{name: value})
        assert s.params.get(name) in (0.05, False, True)
    assert "search.arrival_m" in parameter_names()


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"arena_m": -1.0}, "arena_m"),
        ({"robots": 0}, "robots"),
        ({"robots": 2.5}, "robots"),
        ({"resources": "many"}, "resources"),
        ({"distribution": "gaussian"}, "distribution"),
        ({"preset": "mine"}, "preset"),
        ({"cell_m": float("nan")}, "cell_m"),
        ({"overrides": (("search.arrival_m", -1.0),)}, "search.arrival_m"),
        ({"overrides": (("gcfa.spiral_give_up", "perhaps"),)}, "gcfa.spiral_give_up"),
        ({"overrides": (("no.such", 1),)}, "no.such"),
        ({"overrides": (("cpfa.informed_turn", "zigzag"),)}, "cpfa.informed_turn"),
        ({"robots": 900, "arena_m": 8.0}, "robots"),
    ],
)
def test_bad_values_name_the_field(changes, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        Scenario(**changes)


def test_toml_file_with_nested_and_dotted_params(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        'arena_m = 8\nrobots = 4\nalgorithm = "cpfa"\n'
        '[params]\n"search.arrival_m" = 0.1\n[params.gcfa]\nqueue_max = 10\n'
    )
    s = load_scenario(f)
    assert (s.arena_m, s.robots, s.algorithm) == (8.0, 4, "cpfa")
    assert s.params.search.arrival_m == 0.1 and s.params.gcfa.queue_max == 10


def test_toml_errors_are_clear(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("arena_m = [\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="colour"):
        scenario_from_mapping({"colour": "red"})


def test_hash_ignores_seed_but_not_parameters():
    a = Scenario(seed=1)
    assert a.hash() == Scenario(seed=2).hash()
    assert a.hash() != a.with_overrides(**{"search.arrival_m": 0.05}).hash()
