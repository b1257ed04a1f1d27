"""The person's parameters: bad values are refused with an error that names the field."""

from __future__ import annotations

import re

import pytest

from friwalk_mj import scenarios


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("person.perception.delay=-0.1", "person.perception.delay must lie in"),
        ("person.perception.delay=3", "person.perception.delay must lie in"),
        ("person.perception.position_noise=2", "position_noise must lie in"),
        ("person.perception.noise_time_constant=0", "noise_time_constant must lie in"),
        ("person.gait.amplitude=1.5", "person.gait.amplitude must lie in"),
        ("person.gait.sway=-0.1", "person.gait.sway must lie in"),
        ("person.gait.step_frequency=5", "person.gait.step_frequency must lie in"),
        ("person.resistance=1.5", "person.resistance must lie in"),
        ("person.resistance=-0.1", "person.resistance must lie in"),
        ("person.fatigue.rate=2", "person.fatigue.rate must lie in"),
        ("person.fatigue.floor=1.2", "person.fatigue.floor must lie in"),
        ("person.kind=zombie", "person.kind must be one of"),
        ("person.lookahead=0", "person.lookahead must be finite and > 0"),
        ("person.lookahead=50", "person.lookahead must lie in"),
        ("person.lapse_duration=-1", "person.lapse_duration must be finite and > 0"),
        ("person.walk_time=1e9", "person.walk_time must lie in"),
        ("person.population=young", "person.population must be one of"),
    ],
)
def test_a_bad_person_is_refused_naming_the_field(override: str, message: str) -> None:
    with pytest.raises(scenarios.ScenarioError, match=re.escape(message)):
        scenarios.with_overrides(scenarios.get("paper-cooperative"), [override])


def _own_person(tmp_path, body: str) -> scenarios.Scenario:
    file = tmp_path / "mine.py"
    file.write_text(
        "from friwalk_mj.plant import HandleForces\n"
        "class Mine:\n"
        "    def step(self, truth):\n"
        f"        {body}\n"
        "def make(context):\n"
        "    return Mine()\n"
        "def nothing(context):\n"
        "    return None\n"
    )
    return scenarios.with_overrides(
        scenarios.get("paper-cooperative"),
        [f"person.kind={file}:make", "plant=unicycle", "duration=1"],
    )


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("return (5.0, 5.0)", r"returned \(5.0, 5.0\); return HandleForces"),
        ("return HandleForces((float('nan'), 0.0), (5.0, 0.0))", "returned HandleForces"),
        ("return HandleForces((5.0, 0.0), (5.0, 0.0), -1.0)", "returned .*, with W >= 0"),
        ("raise RuntimeError('tripped')", "raised RuntimeError: tripped"),
    ],
)
def test_a_person_of_ones_own_that_pushes_no_forces_fails_the_run_naming_it(
    tmp_path, body: str, message: str
) -> None:
    from friwalk_mj.assembly import simulate
    from friwalk_mj.loop import RunAborted

    with pytest.raises(RunAborted, match=rf"person '.*mine.py:make' at t = 0.00 s {message}"):
        simulate(_own_person(tmp_path, body))


def test_a_person_of_ones_own_is_checked_before_the_run(tmp_path) -> None:
    from friwalk_mj.assembly import make_loop
    from friwalk_mj.controllers.validation import InvalidParameter

    scenario = _own_person(tmp_path, "return HandleForces()")
    none = scenarios.with_overrides(scenario, [f"person.kind={tmp_path / 'mine.py'}:nothing"])
    with pytest.raises(InvalidParameter, match=r"returned None, which has no step\(truth\)"):
        make_loop(none)
    with pytest.raises(scenarios.ScenarioError, match="draws the built-in people's fields"):
        scenarios.with_overrides(scenario, ["person.population=older-adults"])
    with pytest.raises(scenarios.ScenarioError, match=r"person\.kind must be one of cooperative"):
        scenarios.with_overrides(scenario, ["person.kind=walker"])
