"""Servo models as data: every required model present, conversions round-trip."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robotd.bus.servo_model import find_servo_model, servo_model_by_number, servo_models

REQUIRED = {"XM430-W350": 1020, "XM430-W210": 1030, "XM540-W270": 1120, "XL430-W250": 1060,
            "XL330-M288": 1200, "XL330-M077": 1190, "XH430-W350": 1010, "MX-28(2.0)": 30,
            "MX-64(2.0)": 311, "MX-106(2.0)": 321, "AX-12A": 12, "AX-18A": 18, "MX-28(1.0)": 29}


def test_every_required_model_with_its_model_number():
    models = servo_models()
    for name, number in REQUIRED.items():
        assert models[name].model_number == number
        assert servo_model_by_number(number).name == name


def test_x_series_addresses_match_the_emanual():
    xm = servo_models()["XM430-W350"]
    expected = {"model_number": (0, 2), "return_delay_time": (9, 1), "operating_mode": (11, 1),
                "max_position_limit": (48, 4), "min_position_limit": (52, 4),
                "torque_enable": (64, 1), "hardware_error_status": (70, 1),
                "bus_watchdog": (98, 1), "goal_current": (102, 2), "profile_velocity": (112, 4),
                "goal_position": (116, 4), "present_current": (126, 2),
                "present_position": (132, 4), "present_temperature": (146, 1)}
    for item, (addr, size) in expected.items():
        assert (xm.item(item).address, xm.item(item).size) == (addr, size), item
    assert xm.item("operating_mode").eeprom and not xm.item("goal_position").eeprom
    assert xm.protocol == 2.0 and xm.position_mode == 3


def test_family_differences_are_data():
    xl430 = servo_models()["XL430-W250"]
    assert not xl430.has("goal_current") and xl430.item("present_load").address == 126
    ax = servo_models()["AX-12A"]
    assert ax.protocol == 1.0 and ax.item("goal_position").address == 30
    assert ax.item("goal_position").size == 2 and ax.center_ticks == 512
    assert math.isclose(ax.ticks_per_rad, 1024 / math.radians(300))


def test_name_lookup_ignores_case_and_spaces():
    assert find_servo_model("mx-28 (2.0)").name == "MX-28(2.0)"
    assert find_servo_model("xm430-w350").name == "XM430-W350"
    assert find_servo_model("XM999") is None


def test_centre_tick_is_the_offset_angle():
    xm = servo_models()["XM430-W350"]
    assert xm.rad_to_ticks(0.3, 1, 0.3) == 2048
    assert xm.rad_to_ticks(0.0) == 2048 and xm.rad_to_ticks(math.pi / 2) == 3072
    assert xm.rad_to_ticks(math.pi / 2, -1) == 1024


def test_hardware_error_decode():
    xm = servo_models()["XM430-W350"]
    assert xm.decode_hardware_error(0b100100) == ["overheating", "overload"]
    assert xm.decode_hardware_error(0) == []


@pytest.mark.parametrize("name", sorted(REQUIRED))
@given(frac=st.floats(0.0, 1.0), direction=st.sampled_from([1, -1]),
       offset=st.floats(-1.0, 1.0))
def test_rad_ticks_round_trip(name, frac, direction, offset):
    servo = servo_models()[name]
    lo, hi = servo.reachable(direction, offset)
    angle = lo + frac * (hi - lo)
    ticks = servo.rad_to_ticks(angle, direction, offset)
    assert servo.position_min_ticks <= ticks <= servo.position_max_ticks
    back = servo.ticks_to_rad(ticks, direction, offset)
    assert abs(back - angle) <= 0.5 / servo.ticks_per_rad + 1e-12  # within half a tick
    assert servo.rad_to_ticks(back, direction, offset) == ticks  # ticks round-trip exactly


def test_goals_are_clipped_to_the_position_range():
    xm = servo_models()["XM430-W350"]
    assert list(xm.rad_to_ticks(np.array([-10.0, 10.0]))) == [0, 4095]
