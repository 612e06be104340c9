"""Parameters: documented defaults, override files, refusals that name the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.errors import ParameterError
from groundstation.planning.params import (
    DEFAULT_FILE,
    B2Params,
    default_toml,
    load_params,
    to_toml,
)


def test_shipped_file_is_the_documented_defaults() -> None:
    assert DEFAULT_FILE.read_text(encoding="utf-8") == default_toml()
    assert load_params(DEFAULT_FILE) == B2Params()


def test_paper_values_and_total_mass() -> None:
    p = B2Params()
    assert (p.wing.mass_kg, p.tail.mass_kg) == (0.007, 0.002)
    assert (p.wing.span_m, p.wing.chord_m, p.environment.rho_kgm3) == (0.22, 0.24, 1.1839)
    assert p.total_mass_kg == pytest.approx(0.100)
    assert p.flapping.frequency_hz == 10.0
    # every value says where it comes from
    for line in default_toml().splitlines():
        if "=" in line:
            assert "#" in line, line


def test_override_file_changes_only_its_keys(tmp_path: Path) -> None:
    f = tmp_path / "o.toml"
    f.write_text("[pronation]\namplitude_deg = 25\n[tail]\nchord_m = 0.12\n")
    p = load_params(f)
    assert p.pronation.amplitude_deg == 25.0 and p.tail.chord_m == 0.12
    assert p.wing == B2Params().wing
    assert load_params(None, {"wing": {"mass_kg": 0.008}}).wing.mass_kg == 0.008


def test_round_trip_through_toml(tmp_path: Path) -> None:
    p = B2Params().with_values(flapping={"frequency_hz": 8.5})
    f = tmp_path / "p.toml"
    f.write_text(to_toml(p))
    assert load_params(f) == p


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("[body]\nmass_kg = -0.01\n", "body.mass_kg"),
        ("[wing]\nchord_m = 0\n", "wing.chord_m"),
        ("[wing]\ncom_chord_fraction = 1.5\n", "wing.com_chord_fraction"),
        ("[bounds]\ntail_min_deg = 10\ntail_max_deg = 5\n", "bounds.tail_min_deg"),
        ("[bounds]\ntf_min_s = 0.01\n", "bounds.tf_min_s"),
        ("[flapping]\namplitude_deg = 'big'\n", "flapping.amplitude_deg"),
        ("[wing]\nspan = 0.2\n", "wing.span"),
        ("[wings]\nspan_m = 0.2\n", "[wings]"),
    ],
)
def test_nonsense_is_refused_naming_the_field(tmp_path: Path, text: str, field: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ParameterError, match=field.replace("[", r"\[").replace("]", r"\]")):
        load_params(f)


def test_missing_or_broken_file(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="does not exist"):
        load_params(tmp_path / "nope.toml")
    f = tmp_path / "broken.toml"
    f.write_text("[body\nmass_kg = 1")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_params(f)
