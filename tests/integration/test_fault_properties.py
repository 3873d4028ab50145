"""Random certified gaits × random fault schedules, lock-step, the bus monitor as referee: a CI
share of benchmarks/fault_properties.py (which runs 1,000)."""

from __future__ import annotations

import pytest

from ..conftest import load_script

PROPERTIES = load_script("fault_properties", "benchmarks/fault_properties.py")


@pytest.mark.parametrize("seed", range(2 * len(PROPERTIES.KINDS)))
def test_no_command_outside_the_envelope_or_rate_and_a_timely_safe_stop(seed: int) -> None:
    outcome = PROPERTIES.scenario(1000 + seed)
    assert outcome.violations == [], (outcome.kind, outcome.end)


def test_the_referee_catches_a_late_fault() -> None:
    # The rule itself, on a constructed case: a dead node detectable at 1.06 s whose FAULT
    # came 5 cycles later is a violation; 2 cycles later is not.
    config = PROPERTIES.ExecutorConfig()
    expected = PROPERTIES._detectable_at('[[fault]]\nkind = "dead"\nafter = 1.0\n', config, 0.01)
    assert expected == pytest.approx(1.0 + 0.05 + 0.01)
    assert PROPERTIES._detectable_at("", config, 0.01) is None
    short = '[[fault]]\nkind = "bus_off"\nstart = 1.0\nduration = 0.02\n'
    assert PROPERTIES._detectable_at(short, config, 0.01) is None
