"""docs/figures/system.svg is what ``python -m gyrover.system.diagram`` draws."""

from pathlib import Path

from gyrover.system.diagram import svg


def test_the_committed_process_diagram_is_the_generated_one():
    doc = Path(__file__).parents[1] / "docs" / "figures" / "system.svg"
    assert doc.read_text() == svg()
    assert "telemetry (50 Hz)" in svg()  # the communication server's one input stream
