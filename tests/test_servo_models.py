"""Servo models as data: every required model present, conversions round-trip."""

import math
from importlib import resources

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from robotd.servos.model import find_servo_model, servo_model_by_number, servo_models

REQUIRED = {"XM430-W350": 1020, "XM430-W210": 1030, "XM540-W270": 1120, "XL430-W250": 1060,
            "XL330-M288": 1200, "XL330-M077": 1190, "XH430-W350": 1010, "MX-28(2.0)": 30,
            "MX-64(2.0)": 311, "MX-106(2.0)": 321, "AX-12A": 12, "AX-18A": 18, "MX-28(1.0)": 29,
            "MX-64(1.0)": 310, "MX-106(1.0)": 320, "XL-320": 350, "XC330-M181": 1230,
            "XC330-M288": 1240, "XC330-T181": 1210, "XC330-T288": 1220, "XC430-W150": 1070,
            "XC430-W240": 1080, "XM540-W150": 1130, "XH430-W210": 1000, "XH430-V210": 1050,
            "XH430-V350": 1040}


def test_every_required_model_with_its_model_number():
    models = servo_models()
    for name, number in REQUIRED.items():
        assert models[name].model_number == number
        assert servo_model_by_number(number).name == name


DATA = resources.files("robotd.servos")


def test_every_data_file_loads_and_model_numbers_are_unique_per_protocol():
    files = [e.name for e in DATA.iterdir() if e.name.endswith(".yaml")
             and not e.name.startswith("table_")]
    models = servo_models()
    assert len(models) == len(files)
    for name in files:
        d = yaml.safe_load(DATA.joinpath(name).read_text())
        assert d["name"] in models, name
        assert name == d["name"].replace("(", "_").replace(")", "") + ".yaml", name
    numbers = [(m.protocol, m.model_number) for m in models.values()]
    assert len(numbers) == len(set(numbers))


@pytest.mark.parametrize("name", sorted(servo_models()))
def test_control_table_is_consistent(name):
    """Items do not overlap, have a register size (1, 2, 4 bytes), hold the position range,
    EEPROM ends where the table says, and every gain names writable items of the table."""
    m = servo_models()[name]
    spans = sorted((i.address, i.address + i.size, k) for k, i in m.items.items())
    for (_, end, a), (start, _, b) in zip(spans, spans[1:], strict=False):
        assert end <= start, f"{a} overlaps {b}"
    assert all(i.size in (1, 2, 4) for i in m.items.values())
    for item in ("model_number", "id", "baud_rate", "return_delay_time", "torque_enable",
                 "goal_position", "present_position", "present_temperature", m.speed_item):
        assert m.has(item), item
    assert m.item("model_number").address == 0 and m.item("model_number").size == 2
    assert 1 << 8 * m.item("goal_position").size > m.position_max_ticks
    assert m.item("torque_enable").writable and not m.item("torque_enable").eeprom
    assert m.item("id").eeprom and not m.item("present_position").writable
    assert m.has("hardware_error_status") or m.protocol == 1.0
    assert m.center_ticks == m.resolution_ticks // 2 and m.position_min_ticks == 0
    assert m.position_max_ticks == m.resolution_ticks - 1
    assert m.baud_codes and 1_000_000 in m.baud_codes.values()
    for gain in m.gains.values():
        assert gain.minimum <= gain.default <= gain.maximum, gain
        for item in gain.items:
            assert m.item(item).writable and not m.item(item).eeprom, item
            assert gain.maximum < 1 << 8 * m.item(item).size, item
    if m.protocol == 2.0 and m.has("min_position_limit"):
        assert m.position_mode == 3 and m.item("goal_position").size == 4


@pytest.mark.parametrize("name", sorted(servo_models()))
def test_figures_are_physically_sane(name):
    """Stall torque and no-load speed of a small servo; the motor's output at half stall and
    half speed (its peak) a few to tens of watts; the saturation error from the factory P gain
    and the PWM limit where the data says so."""
    m = servo_models()[name]
    assert 0.1 <= m.stall_torque_nm <= 15 and 20 <= m.max_speed_rpm <= 500
    assert 3.0 <= m.nominal_voltage <= 24.0
    peak_w = m.stall_torque_nm * m.max_speed / 4
    assert 0.5 < peak_w < 25, peak_w
    assert 0.1 <= m.velocity_unit_rpm <= 0.3 and m.speed_item
    assert 0 < m.sim_armature < 0.1
    assert math.radians(2) < m.sim_saturation_error < math.radians(30)
    tick_deg = m.resolution_span_deg / m.resolution_ticks
    if m.protocol == 2.0 and m.has("position_p_gain"):  # PWM limit 885, KPP = P/128
        want = 885 / (m.default_gains["p"] / 128) * tick_deg
        assert math.degrees(m.sim_saturation_error) == pytest.approx(want, rel=0.02)
    elif m.has("p_gain") and m.protocol == 1.0:  # MX (1.0): PWM 1023, KP = P/8
        want = 1023 / (m.default_gains["p"] / 8) * tick_deg
        assert math.degrees(m.sim_saturation_error) == pytest.approx(want, rel=0.02)
    elif m.has("cw_compliance_slope"):  # AX: full torque past margin + slope
        want = m.default_gains["slope"] * tick_deg
        assert math.degrees(m.sim_saturation_error) == pytest.approx(want, rel=0.02)


def test_multi_servo_reads_each_model_answers():
    models = servo_models()
    for name in ("AX-12A", "AX-18A"):
        assert not (models[name].bulk_read or models[name].sync_read), name
    for name in ("MX-28(1.0)", "MX-64(1.0)", "MX-106(1.0)"):
        assert models[name].bulk_read and not models[name].sync_read, name
    assert not models["XL-320"].bulk_read and not models["XL-320"].sync_read
    for m in models.values():
        if m.protocol == 2.0 and m.has("position_p_gain"):
            assert m.sync_read and m.bulk_read, m.name
        if m.fast_sync_read:
            assert m.sync_read, m.name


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
    xc430 = servo_models()["XC430-W150"]
    assert not xc430.has("goal_current") and xc430.item("present_load").address == 126
    xl320 = servo_models()["XL-320"]
    assert xl320.protocol == 2.0 and xl320.item("goal_position").address == 30
    assert (xl320.item("present_position").address, xl320.item("torque_limit").address) == (37, 35)
    assert xl320.ticks_per_rad == pytest.approx(1024 / math.radians(300))
    mx28, mx64, mx106 = (servo_models()[n] for n in ("MX-28(1.0)", "MX-64(1.0)", "MX-106(1.0)"))
    assert not mx28.has("current") and mx64.item("current").address == 68
    assert mx106.item("drive_mode").address == 10 and not mx64.has("drive_mode")
    assert 7 not in servo_models()["XC330-M181"].baud_codes  # 4 Mbps at most
    ax = servo_models()["AX-12A"]
    assert ax.protocol == 1.0 and ax.item("goal_position").address == 30
    assert ax.item("goal_position").size == 2 and ax.center_ticks == 512
    assert math.isclose(ax.ticks_per_rad, 1024 / math.radians(300))


def test_name_lookup_ignores_case_and_spaces():
    assert find_servo_model("mx-28 (2.0)").name == "MX-28(2.0)"
    assert find_servo_model("MX-64(1.0)").name == "MX-64(1.0)"
    assert find_servo_model("mx-106 (1.0)").name == "MX-106(1.0)"
    assert find_servo_model("xl-320").name == "XL-320"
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
