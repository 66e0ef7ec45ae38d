"""The behaviour does not change: the 22-trial check's records, committed once, are
produced again field for field (all but provenance and wall time)."""

import json
from pathlib import Path

import pytest

from protocol.provenance import PROVENANCE_FIELDS

from script_loader import script

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data" / "behaviour_records.json"
UNCOMPARED = ("wall_s", *PROVENANCE_FIELDS)


SCRIPT = script("behaviour_records")
EXPECTED = json.loads(DATA.read_text())


def _compared(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in UNCOMPARED}


def test_the_check_has_its_22_trials():
    assert len(EXPECTED) == len(SCRIPT.scenarios()) == 22


def test_every_committed_trial_collects_everything_and_its_fractions_rise_to_its_completion():
    """Of the three algorithms on each distribution; the test below shows that today's code
    gives these very records."""
    for r in EXPECTED:
        assert r["collected"] == r["resources"] and not r["censored"], (r["algorithm"], r["distribution"])
        times = r["fraction_times_s"]
        assert r["completion_time_s"] == times[-1] and times == sorted(times)


@pytest.mark.slow
@pytest.mark.parametrize("index", range(22))
def test_a_trial_gives_its_committed_record(index):
    from experiments.engine import run_trial

    record = json.loads(json.dumps(run_trial(SCRIPT.scenarios()[index])))  # as stored
    assert _compared(record) == _compared(EXPECTED[index])
