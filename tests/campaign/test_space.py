"""The sweep's axes and the flight key: parsing, refusals, and a key made of every input."""

from __future__ import annotations

import dataclasses

import pytest

from groundstation.campaign import plants
from groundstation.campaign.preflight import check_size
from groundstation.campaign.space import (
    FlightSpec,
    Sweep,
    nearest_point,
    parse_assignment,
    parse_axis,
    parse_values,
)
from groundstation.errors import InputError
from groundstation.hil.flight import FlightConfig
from groundstation.hil.launch_profile import LaunchSpread
from groundstation.hil.sensors import SensorParams


def test_ranges_include_both_ends_and_lists_keep_their_order() -> None:
    assert parse_values("7:11:0.5", "speed") == (7, 7.5, 8, 8.5, 9, 9.5, 10, 10.5, 11)
    assert parse_values("-6:6:3", "angle") == (-6, -3, 0, 3, 6)
    assert parse_values("0.1:0.3:0.1", "throw") == (0.1, 0.2, 0.3)  # not 0.30000000000000004
    assert parse_values("9, 7,8.5", "speed") == (9, 7, 8.5)
    assert parse_values("9", "speed") == (9,)
    assert parse_values("7:7:1", "speed") == (7,)


@pytest.mark.parametrize(
    ("text", "cause"),
    [
        ("11:7:0.5", r"inverted \(stop below start\): write 7:11:0.5"),
        ("7:11:0", "step must be > 0"),
        ("7:11:-1", "step must be > 0"),
        ("7:11", "START:STOP:STEP"),
        ("", "START:STOP:STEP"),
        ("7,,8", "START:STOP:STEP"),
        ("fast", "START:STOP:STEP"),
        ("7,nan", "finite"),
        ("7,8,7", "given twice"),
        ("0:1e9:1", "at most"),
    ],
)
def test_bad_axes_are_refused_naming_the_cause(text: str, cause: str) -> None:
    with pytest.raises(InputError, match=cause):
        parse_values(text, "speed")


def test_axis_names() -> None:
    assert parse_axis("angle", "-2,2").unit == "deg"
    assert parse_assignment("TRIG_COUNT=3:5:1", "fc.").name == "fc.TRIG_COUNT"
    with pytest.raises(InputError, match="unknown sweep axis 'spin'"):
        parse_axis("spin", "1")
    with pytest.raises(InputError, match="write NAME=VALUES"):
        parse_assignment("TRIG_COUNT", "fc.")
    with pytest.raises(InputError, match="given twice"):
        Sweep((parse_axis("speed", "8"), parse_axis("speed", "9")), runs=1)
    with pytest.raises(InputError, match="runs must be >= 1"):
        Sweep((), runs=0)


def test_grid_is_the_product_and_every_point_gets_the_same_seeds() -> None:
    sweep = Sweep((parse_axis("speed", "8,9"), parse_axis("angle", "-1,0,1")), runs=3, seed=10)
    specs = sweep.flights(reference=0xABC)
    assert sweep.n_points == 6 and sweep.n_flights == len(specs) == 18
    assert [s.seed for s in specs[:3]] == [10, 11, 12]
    assert {s.seed for s in specs} == {10, 11, 12}
    assert specs[4].config.speed_ms == 8 and specs[4].config.angle_offset_deg == 0
    assert len({s.key for s in specs}) == 18
    assert [a.name for a in sweep.main_axes] == ["speed", "angle"]
    assert nearest_point(sweep, {"angle": 0.4}) == {"speed": 9, "angle": 0}  # speed: middle


def _spec(**changes: object) -> FlightSpec:
    base = FlightSpec(0x1234, FlightConfig(seed=3), (("servo_tau_pos_s", 0.02),))
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def test_the_key_is_every_input_of_the_flight_not_the_seed_alone() -> None:
    key = _spec().key
    cfg = FlightConfig(seed=3)
    other_inputs = [
        _spec(reference=0x1235),
        _spec(config=dataclasses.replace(cfg, seed=4)),
        _spec(config=dataclasses.replace(cfg, speed_ms=9.5)),
        _spec(config=dataclasses.replace(cfg, angle_offset_deg=1.0)),
        _spec(config=dataclasses.replace(cfg, throw_duration_s=0.12)),
        _spec(config=dataclasses.replace(cfg, delay_s=0.2)),
        _spec(config=dataclasses.replace(cfg, spread=LaunchSpread.none())),
        _spec(config=dataclasses.replace(cfg, sensors=SensorParams(baro_noise_hpa=0.02))),
        _spec(config=dataclasses.replace(cfg, fc_params=(("TRIG_COUNT", 4.0),))),
        _spec(config=dataclasses.replace(cfg, integrator="vm")),
        _spec(plant=(("servo_tau_pos_s", 0.03),)),
        _spec(plant=()),
    ]
    keys = [s.key for s in other_inputs]
    assert key not in keys and len(set(keys)) == len(keys)
    # how it is run is not an input; nor is 4 another value than 4.0
    same = [
        _spec(config=dataclasses.replace(cfg, b2fc=("/opt/b2fc",), reply_timeout_s=9.0)),
        _spec(point=(("speed", 9.0),)),
    ]
    assert {s.key for s in same} == {key}
    four = dataclasses.replace(cfg, fc_params=(("TRIG_COUNT", 4),))
    assert _spec(config=four).key == other_inputs[8].key


def test_a_sweep_above_the_stated_count_needs_yes() -> None:
    sweep = Sweep((parse_axis("speed", "7:11:0.5"), parse_axis("angle", "-6:6:1")), runs=20)
    with pytest.raises(InputError, match=r"2340 flights \(117 points x 20 runs\).*--yes"):
        check_size(sweep, 2000, yes=False)
    check_size(sweep, 2000, yes=True)
    check_size(sweep, 5000, yes=False)


def test_plant_parameters_are_checked_by_name_and_value() -> None:
    plants.check([{"servo_tau_pos_s": 0.03, "payload_kg": 0.01}, {"wing_aero_scale": 0.9}])
    with pytest.raises(InputError, match=r"plant parameter servo_tau_poss does not exist"):
        plants.check([{"servo_tau_poss": 0.03}])
    with pytest.raises(InputError, match=r"servo_tau_pos_s = 0\.0 out of range"):
        plants.check([{"servo_tau_pos_s": 0.0}])
    with pytest.raises(InputError, match=r"payload_kg = -0\.01 out of range"):
        plants.check([{"payload_kg": -0.01}])
    assert "payload_kg" in plants.known_names() and "motor_tau_s" in plants.known_names()
