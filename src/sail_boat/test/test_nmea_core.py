"""NMEA 0183 lines to readings: the sentences used, their units and frames, and every way a line is dropped."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest
from sail_boat.core.nmea import (
    KNOT_MPS,
    Fix,
    GroundVelocity,
    Heading,
    InstrumentWind,
    NmeaConfig,
    Parsed,
    checksum,
    parse_bytes,
    parse_line,
)
from sail_boat.synth import compass_deg, gga, mwv

CONFIG = NmeaConfig()


def parse(body: str, config: NmeaConfig = CONFIG) -> Parsed:
    return parse_line(checksum(body), config)


def test_checksum_of_a_published_example():
    assert checksum("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,") == \
        "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"


def test_gga_gives_the_fix_its_ellipsoidal_height_hdop_and_time():
    parsed = parse_line("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47", CONFIG)
    assert parsed.fault is None and parsed.sentence_type == "GGA"
    (fix,) = parsed.readings
    assert fix == Fix(pytest.approx(48 + 7.038 / 60), pytest.approx(11 + 31.0 / 60), pytest.approx(592.3), 0.9, 1)
    assert parsed.time_of_day_s == 12 * 3600 + 35 * 60 + 19
    south_west = parse("GNGGA,000001.50,3351.5000,S,15112.0000,W,4,12,,,M,,M,,").readings[0]
    assert (south_west.lat_deg, south_west.lon_deg) == (pytest.approx(-33.858333333), pytest.approx(-151.2))
    assert math.isnan(south_west.altitude_m) and math.isnan(south_west.hdop) and south_west.quality == 4


def test_rmc_gives_a_fix_and_the_velocity_over_ground():
    parsed = parse_line("$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A", CONFIG)
    fix, velocity = parsed.readings
    assert (fix.lat_deg, fix.lon_deg, fix.quality) == (pytest.approx(48.1173), pytest.approx(11.5166667), 1)
    assert velocity == GroundVelocity(pytest.approx(22.4 * KNOT_MPS), 84.4)
    east, north = velocity.east_north_mps
    assert east == pytest.approx(22.4 * KNOT_MPS * math.sin(math.radians(84.4)))
    assert north == pytest.approx(22.4 * KNOT_MPS * math.cos(math.radians(84.4)))
    only_velocity = NmeaConfig(fix_sentences=("GGA",))
    assert [type(r) for r in parse_line(checksum("GPRMC,1,A,4807.0,N,01131.0,E,1.0,90.0,230394,,,A"),
                                        only_velocity).readings] == [GroundVelocity]
    no_speed = parse("GPRMC,1,A,4807.0,N,01131.0,E,,,230394,,,A")  # the fix stands without a speed
    assert [type(r) for r in no_speed.readings] == [Fix]


def test_vtg_speed_in_knots_or_kmh_and_a_still_boat_without_course():
    (velocity,) = parse_line("$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48", CONFIG).readings
    assert velocity == GroundVelocity(pytest.approx(5.5 * KNOT_MPS), 54.7)
    (kmh,) = parse("GPVTG,180.0,T,,M,,N,36.0,K,A").readings
    assert kmh.speed_mps == pytest.approx(10.0) and kmh.east_north_mps == pytest.approx((0.0, -10.0))
    (still,) = parse("GPVTG,,T,,M,0.05,N,0.09,K,A").readings
    assert still.course_deg is None and still.east_north_mps == (0.0, 0.0)
    moving = parse("GPVTG,,T,,M,3.0,N,5.6,K,A")
    assert moving.fault == "empty true_track" and moving.fault_topic == "VTG"


def test_headings_true_and_magnetic_to_enu_yaw():
    for compass, yaw in ((0.0, 90.0), (90.0, 0.0), (180.0, -90.0), (270.0, 180.0), (45.0, 45.0), (360.0, 90.0)):
        (heading,) = parse(f"HEHDT,{compass},T").readings
        assert math.degrees(heading.yaw_rad) == pytest.approx(yaw)
    (magnetic,) = parse("HCHDG,98.3,1.5,E,12.6,W").readings  # true = magnetic + deviation + variation
    assert magnetic.true_deg == pytest.approx(98.3 + 1.5 - 12.6)
    (no_variation,) = parse("HCHDG,350.0,,,,", NmeaConfig(magnetic_variation_deg=15.0)).readings
    assert no_variation.true_deg == pytest.approx(5.0)
    assert compass_deg(Heading(123.45).yaw_rad) == pytest.approx(123.45)


def test_mwv_relative_wind_in_the_instruments_axes():
    (ahead,) = parse("WIMWV,0.0,R,10.0,M,A").readings
    assert ahead.air_velocity == pytest.approx((-10.0, 0.0))  # from ahead the air flows aft
    (starboard,) = parse("WIMWV,90.0,R,20.0,N,A").readings
    assert starboard.speed_mps == pytest.approx(20.0 * KNOT_MPS)
    assert starboard.air_velocity == pytest.approx((0.0, 20.0 * KNOT_MPS))  # from starboard it flows to port (+y)
    for unit, factor in (("K", 1 / 3.6), ("S", 0.44704)):
        assert parse(f"WIMWV,10.0,R,36.0,{unit},A").readings[0].speed_mps == pytest.approx(36.0 * factor)
    assert parse_line(mwv(-3.0, 4.0), CONFIG).readings[0] == InstrumentWind(pytest.approx(53.13, abs=0.01), 5.0)
    assert parse("WIMWV,45.0,T,10.0,M,A") == Parsed("MWV")  # the instrument's true wind: not used, no fault


@pytest.mark.parametrize(("line", "topic", "fault"), [
    ("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*48", "nmea", "bad checksum"),
    ("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", "nmea", "no checksum"),
    ("garbage", "nmea", "no sentence (does not start with $)"),
    ("$", "nmea", "malformed sentence"),
    ("$GP*00", "nmea", "malformed sentence"),
    (checksum("GPXYZ,1,2"), "nmea", "unknown sentence type"),
    ("$GPHDT," + "9" * 200 + ",T*00", "nmea", "line too long"),
    (checksum("GPHDT,nan,T"), "HDT", "non-finite heading"),
    (checksum("GPHDT,inf,T"), "HDT", "non-finite heading"),
    (checksum("GPHDT,,T"), "HDT", "empty heading"),
    (checksum("GPHDT,north,T"), "HDT", "heading not a number"),
    (checksum("GPHDT,361.0,T"), "HDT", "heading out of range"),
    (checksum("GPGGA,123519,,,,,0,00,,,M,,M,,"), "GGA", "no fix"),
    (checksum("GPGGA,123519,4807.0,N,01131.0,E,6,00,,,M,,M,,"), "GGA",
     "fix quality not a measurement (estimated, manual or simulated)"),
    (checksum("GPGGA,123519,,N,01131.0,E,1,08,0.9,,M,,M,,"), "GGA", "empty lat"),
    (checksum("GPGGA,123519,9107.0,N,01131.0,E,1,08,0.9,,M,,M,,"), "GGA", "lat out of range"),
    (checksum("GPGGA,123519,4871.0,N,01131.0,E,1,08,0.9,,M,,M,,"), "GGA", "lat out of range"),
    (checksum("GPGGA,123519,4807.0,X,01131.0,E,1,08,0.9,,M,,M,,"), "GGA", "lat_dir not N or S"),
    (checksum("GPGGA,123519,48x7.0,N,01131.0,E,1,08,0.9,,M,,M,,"), "GGA", "lat not a number"),
    (checksum("GPGGA,123519,4807.0,N,01131.0,E,1,08,nan,,M,,M,,"), "GGA", "non-finite horizontal_dil"),
    (checksum("GPRMC,123519,V,,,,,,,230394,,"), "RMC", "void (status V or mode N)"),
    (checksum("GPVTG,10.0,T,,M,1.0,N,1.9,K,N"), "VTG", "void (mode N)"),
    (checksum("WIMWV,45.0,R,10.0,M,V"), "MWV", "invalid (status V)"),
    (checksum("WIMWV,45.0,X,10.0,M,A"), "MWV", "reference not R or T"),
    (checksum("WIMWV,45.0,R,10.0,Q,A"), "MWV", "wind_speed_units not K, M, N or S"),
    (checksum("WIMWV,45.0,R,-1.0,M,A"), "MWV", "wind_speed out of range"),
    (checksum("HCHDG,98.3,1.5,Q,12.6,W"), "HDG", "dev_dir not E or W"),
])
def test_a_bad_line_is_dropped_with_its_reason(line, topic, fault):
    parsed = parse_line(line, CONFIG)
    assert (parsed.readings, parsed.fault_topic, parsed.fault) == ((), topic, fault)


def test_bytes_that_are_no_ascii_line_and_blank_lines():
    assert parse_bytes(b"$GPHDT,12.0,T*\xff\xfe", CONFIG).fault == "not ASCII"
    assert parse_bytes(None, CONFIG).fault == "line too long"  # what the splitter hands on for one
    assert parse_bytes(b"  \r", CONFIG) is None
    assert parse_bytes(checksum("HEHDT,12.0,T").encode() + b"\r", CONFIG).readings == (Heading(12.0),)


def test_without_required_checksums_a_sentence_without_one_is_read_and_a_wrong_one_still_refused():
    lax = NmeaConfig(require_checksum=False)
    assert parse_line("$HEHDT,12.0,T", lax).readings == (Heading(12.0),)
    assert parse_line("$HEHDT,12.0,T*00", lax).fault == "bad checksum"


def test_known_sentences_not_used_are_ignored_not_faults():
    for body in ("GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00", "SDDBT,1.0,f,0.3,M,0.2,F",
                 "GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1"):
        parsed = parse(body)
        assert parsed.readings == () and parsed.fault is None, body
    zda = parse("GPZDA,160012.71,11,03,2004,-1,00")
    assert zda.fault is None and zda.time_of_day_s == pytest.approx(16 * 3600 + 12.71)
    only_rmc = NmeaConfig(fix_sentences=("RMC",))
    assert parse_line(gga(100.0, 53.5, 10.0), only_rmc) == Parsed("GGA", time_of_day_s=100.0)


def test_a_bad_config_is_refused():
    with pytest.raises(ValueError, match="fix_sentences"):
        NmeaConfig(fix_sentences=("VTG",))
    with pytest.raises(ValueError, match="magnetic_variation_deg"):
        NmeaConfig(magnetic_variation_deg=math.nan)


FIELD = st.one_of(st.text(alphabet="0123456789.-+eEnaif NSEWARTVMK", max_size=12), st.floats().map(str))


@settings(max_examples=400, deadline=None)
@given(kind=st.sampled_from(["GPGGA", "GPRMC", "GPVTG", "HEHDT", "HCHDG", "WIMWV", "GPZDA"]),
       fields=st.lists(FIELD, max_size=16))
def test_any_fields_of_a_used_sentence_give_readings_or_a_fault_never_an_exception(kind, fields):
    parsed = parse_line(checksum(",".join([kind, *fields])), CONFIG)
    assert isinstance(parsed, Parsed)
    for reading in parsed.readings:
        may_be_nan = {"altitude_m", "hdop"} if isinstance(reading, Fix) else set()  # NaN: not given
        assert all(math.isfinite(v) for k, v in vars(reading).items() if isinstance(v, float) and k not in may_be_nan)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_give_a_parsed_line_or_nothing(raw):
    result = parse_bytes(raw, CONFIG)
    assert result is None or isinstance(result, Parsed)
