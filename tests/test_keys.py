"""docs/scenarios.md documents every key that a scenario accepts, and is current."""

from __future__ import annotations

from pathlib import Path

import pytest

from gyrover.control import list_controllers
from gyrover.keys import keys_markdown
from gyrover.scenario import PARAM_KEYS, SIM_KEYS, STATE_KEYS, _hardware_keys
from gyrover.tasks import get_task

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"


def test_docs_scenarios_is_current():
    assert DOC.read_text().strip() == keys_markdown().strip(), (
        "docs/scenarios.md is stale: regenerate it with `gyrover keys > docs/scenarios.md`")


@pytest.mark.parametrize("c", list_controllers(), ids=lambda c: f"{c.task}-{c.name}")
def test_every_key_is_documented(c):
    text = DOC.read_text()
    keys = set(STATE_KEYS) | set(SIM_KEYS) | set(PARAM_KEYS) | set(c.gains.model_fields)
    keys |= set(get_task(c.task).keys) | set(_hardware_keys())
    missing = sorted(k for k in keys if f"`{k}`" not in text)
    assert not missing
