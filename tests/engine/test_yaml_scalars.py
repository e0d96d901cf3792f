"""The engine reads YAML with 1.2 core-schema scalars: CMU trial names like 07_03 stay strings."""
import pytest

from keypose_flow.engine.spec import parse_set
from keypose_flow.engine.yamlio import safe_load


@pytest.mark.parametrize("text, expected", [
    ("07_03", "07_03"), ("64_10", "64_10"), ("1:30", "1:30"), ("yes", "yes"), ("off", "off"),
    ("12", 12), ("-3", -3), ("0x1f", 31), ("0o17", 15), ("1.5", 1.5), ("1e-3", 0.001),
    ("true", True), ("False", False), ("null", None), ("[1, 2.0, a]", [1, 2.0, "a"]),
])
def test_scalars_follow_yaml_1_2(text, expected):
    assert safe_load(f"v: {text}")["v"] == expected


def test_set_keeps_trial_names_as_strings():
    assert parse_set("scene.trial=07_03") == ("scene", "trial", "07_03")
    assert parse_set("refine.n_particles=200") == ("refine", "n_particles", 200)
