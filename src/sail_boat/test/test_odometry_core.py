"""Odometry in the course's map from noise-free fixes, headings and velocities of a known track; what gives none;
the yaw rate of headings and the wind instrument's mounting."""

from __future__ import annotations

import math

import pytest
from sail_boat.core.nmea import NmeaConfig, parse_line
from sail_boat.core.odometry import OdomAssembler, OdomConfig
from sail_boat.core.wind import WindFrames, WindMount
from sail_boat.core.yaw_rate import YawRateEstimator
from sail_boat.synth import circle_track, epoch_sentences, geodetic
from sail_sim.core import Course, shipped_course

LAKE = Course.from_yaml(shipped_course("course_lake_geo"))
CONFIG = OdomConfig(*LAKE.datum)
POSITION_TOLERANCE_M = 0.01  # the sentences' 6 decimals of arc minutes are 2 mm; the rest is pymap3d's round trip


def track():
    """A boat circling at 2 m/s and 6 deg/s with 8 deg of leeway, from a start of the lake, at 10 Hz."""
    start = tuple(LAKE.starts[0])
    return circle_track(200, 0.1, 2.0, math.radians(6.0), leeway_rad=math.radians(8.0), start=start)


def ns(t_s: float) -> int:
    return round(t_s * 1e9)


def replay(lines_of_epochs, assembler: OdomAssembler) -> list:
    """Feed each epoch's lines as one stamp; return every odometry (or fault) the assembler gives, in order."""
    nmea, out = NmeaConfig(), []
    for t_s, lines in lines_of_epochs:
        for line in lines:
            for reading in parse_line(line, nmea).readings:
                kind = type(reading).__name__
                if kind == "Heading":
                    out += assembler.heading(ns(t_s), reading.yaw_rad)
                elif kind == "GroundVelocity":
                    assembler.velocity(ns(t_s), *reading.east_north_mps)
                else:
                    out += assembler.fix(ns(t_s), reading.lat_deg, reading.lon_deg)
    return out


def test_a_synthesised_stream_gives_the_track_within_millimetres():
    points = track()
    odometry = replay([(p.t_s, epoch_sentences(p, LAKE.datum)) for p in points], OdomAssembler(CONFIG))
    assert len(odometry) == 200
    for point, odom in zip(points, odometry, strict=True):
        assert odom.stamp_ns == ns(point.t_s)
        assert math.hypot(odom.x_m - point.x_m, odom.y_m - point.y_m) < POSITION_TOLERANCE_M
        assert odom.yaw_rad == pytest.approx(point.yaw_rad, abs=math.radians(0.006))  # 2 decimals of a degree
        assert odom.surge_mps == pytest.approx(2.0 * math.cos(math.radians(8.0)), abs=2e-3)
        assert odom.sway_mps == pytest.approx(2.0 * math.sin(math.radians(8.0)), abs=2e-3)  # leeway to port
        assert odom.velocity_from == "ground velocity"
    assert [o.yaw_rate_radps for o in odometry[10:]] == pytest.approx([math.radians(6.0)] * 190, abs=1e-3)
    assert odometry[0].yaw_rate_radps == 0.0  # one heading: no rate yet


def test_a_fix_before_its_heading_waits_for_it():
    points = track()[:50]
    fix_first = [(p.t_s, epoch_sentences(p, LAKE.datum)[::-1]) for p in points]  # GGA, VTG, HDT
    odometry = replay(fix_first, OdomAssembler(CONFIG))
    assert len(odometry) == 50
    assert [o.yaw_rad for o in odometry] == pytest.approx([p.yaw_rad for p in points], abs=math.radians(0.006))


def test_without_a_recent_heading_a_fix_gives_no_odometry():
    assembler = OdomAssembler(CONFIG)
    lat, lon = LAKE.datum
    assert assembler.fix(ns(10.0), lat, lon) == []  # waiting for a heading
    assert assembler.fix(ns(11.0), lat, lon) == ["no heading within max_heading_age_s"]  # the first gave up
    (odom,) = assembler.heading(ns(11.2), 0.5)  # the second takes the heading 0.2 s after it
    assert (odom.stamp_ns, odom.yaw_rad) == (ns(11.0), 0.5)
    (odom,) = assembler.fix(ns(11.2), lat, lon)  # a heading as new as the fix: at once
    assert odom.yaw_rad == 0.5
    assert assembler.heading(ns(11.3), 0.6) == []  # nobody waiting
    assert assembler.fix(ns(11.4), lat, lon) == []
    assert assembler.heading(ns(11.35), 0.7) == []  # older than the waiting fix: no release
    (odom,) = assembler.heading(ns(11.6), 0.8)
    assert odom.yaw_rad == 0.7  # the nearest of 11.3, 11.35 and 11.6 to 11.4
    assert assembler.fix(ns(13.0), lat, lon) == []
    assert assembler.heading(ns(14.5), 0.9) == ["no heading within max_heading_age_s"]


def test_velocity_from_the_fixes_without_a_ground_velocity_and_zero_without_either():
    assembler = OdomAssembler(CONFIG)
    points = circle_track(3, 1.0, 3.0, 0.0, start=(100.0, 50.0, math.radians(30.0)))
    results = []
    for point in points:
        assembler.heading(ns(point.t_s), point.yaw_rad)
        results += assembler.fix(ns(point.t_s), *geodetic(point, LAKE.datum))
    assert [r.velocity_from for r in results] == ["none", "fixes", "fixes"]
    assert (results[0].surge_mps, results[0].sway_mps) == (0.0, 0.0)
    assert results[2].surge_mps == pytest.approx(3.0, abs=1e-3) and results[2].sway_mps == pytest.approx(0, abs=1e-3)
    assembler.velocity(ns(points[-1].t_s - 5.0), 9.0, 9.0)  # too old for the next fix
    assembler.heading(ns(points[-1].t_s + 0.5), points[-1].yaw_rad)
    (later,) = assembler.fix(ns(points[-1].t_s + 0.5), *geodetic(points[-1], LAKE.datum))
    assert later.velocity_from == "fixes" and later.surge_mps == pytest.approx(0.0, abs=1e-3)


def test_a_gyro_rate_is_taken_as_it_is_and_a_far_fix_is_refused():
    assembler = OdomAssembler(CONFIG)
    assembler.heading(ns(1.0), 0.0, yaw_rate_radps=0.25)
    assert assembler.fix(ns(1.0), *LAKE.datum)[0].yaw_rate_radps == 0.25
    assert assembler.fix(ns(1.0), LAKE.datum[0] + 1.0, LAKE.datum[1]) == \
        ["farther from the datum than max_distance_from_datum_m"]  # 111 km north
    with pytest.raises(ValueError, match="lat_deg"):
        OdomConfig(95.0, 0.0)
    with pytest.raises(ValueError, match="max_heading_age_s"):
        OdomConfig(0.0, 0.0, max_heading_age_s=0.0)


def test_the_yaw_rate_of_headings_unwraps_across_pi_and_restarts_after_a_gap():
    estimator = YawRateEstimator(window_s=0.5, max_gap_s=1.0)
    rate = 1.0
    yaws = [math.remainder(3.0 + rate * 0.1 * k, 2 * math.pi) for k in range(20)]  # through +pi to -pi
    rates = [estimator.add(0.1 * k, yaw) for k, yaw in enumerate(yaws)]
    assert rates[0] is None and rates[1:] == pytest.approx([rate] * 19)
    assert estimator._samples[-1][0] - estimator._samples[0][0] == pytest.approx(0.5)  # the window's span
    assert estimator.add(5.0, 0.0) is None  # 3 s after the last heading: a new window
    assert estimator.add(5.0, 0.1) is None  # a stamp that does not advance: a new window too
    with pytest.raises(ValueError):
        YawRateEstimator(window_s=0.0)


def test_the_wind_instrument_turned_on_its_mount_and_scaled():
    assert WindMount().to_base(-10.0, 0.0) == (-10.0, 0.0)
    x, y = WindMount(mount_offset_deg=90.0, speed_scale=1.1).to_base(-10.0, 0.0)  # zero mark to port
    assert (x, y) == (pytest.approx(0.0, abs=1e-12), pytest.approx(-11.0))
    x, y = WindMount(mount_offset_deg=-30.0).to_base(0.0, 5.0)
    assert (x, y) == (pytest.approx(2.5), pytest.approx(5.0 * math.cos(math.radians(30.0))))
    for bad in ({"mount_offset_deg": 181.0}, {"speed_scale": 0.0}, {"mount_offset_deg": math.nan}):
        with pytest.raises(ValueError):
            WindMount(**bad)


def test_each_frame_gets_the_newest_recent_reading_once():
    frames = WindFrames(max_age_s=2.0)
    assert frames.frame(ns(1.0)) == "no wind reading within max_age_s"
    frames.reading(ns(1.5), -3.0, 1.0)
    assert frames.frame(ns(2.0)) == (-3.0, 1.0)
    assert frames.frame(ns(2.0)) == "frame stamp not after the last frame's"
    assert frames.frame(ns(1.9)) == "frame stamp not after the last frame's"
    assert frames.frame(ns(2.0) + 1) == (-3.0, 1.0)  # a nanosecond later is another frame
    assert frames.frame(ns(3.5)) == (-3.0, 1.0)
    assert frames.frame(ns(3.5) + 1) == "no wind reading within max_age_s"
