"""docs/ros2.md's parameter reference is what the nodes declare (`quasivel ros2 parameters`)."""

from pathlib import Path

from quasivel.ros2.cli import parameter_reference

DOC = Path(__file__).resolve().parents[1] / "docs" / "ros2.md"


def test_parameter_section_is_generated_from_the_declared_parameters():
    text = DOC.read_text()
    section = text.split("<!-- quasivel ros2 parameters -->\n", 1)[1].split("<!-- end -->", 1)[0]
    assert section.strip() == parameter_reference().strip()
