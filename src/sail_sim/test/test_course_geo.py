"""Courses charted in latitude/longitude: the datum of the YAML form, GeoJSON courses converted to map metres
about it (pymap3d), their validation, and the shipped lake charted from a real one."""

from __future__ import annotations

import copy
import json
import math
import re

import numpy as np
import pymap3d
import pytest
from sail_sim.core import Course, CourseError, WorldConfig, default_course, describe, shipped_course, world_of
from sail_sim.core.geo_course import MAX_DATUM_DISTANCE_M, enu_of_geodetic
import shapely
import yaml

DATUM = (53.567, 10.005)


def square(lon0: float, lat0: float, side_deg: float) -> list:
    ring = [[lon0, lat0], [lon0 + side_deg, lat0], [lon0 + side_deg, lat0 + side_deg], [lon0, lat0 + side_deg]]
    return [ring + [ring[0]]]


def feature(role: str, kind: str, coordinates, **props) -> dict:
    return {"type": "Feature", "properties": {"role": role, **props},
            "geometry": {"type": kind, "coordinates": coordinates}}


def chart() -> dict:
    """A square lake about 660 m east-west and 1.1 km north-south around the datum, two targets, a start."""
    lat, lon = DATUM
    return {
        "type": "FeatureCollection",
        "properties": {"datum": {"lat_deg": lat, "lon_deg": lon}},
        "features": [
            feature("area", "Polygon", square(lon - 0.005, lat - 0.005, 0.01)),
            feature("target", "Polygon", square(lon + 0.002, lat + 0.002, 0.001), name="northeast"),
            feature("target", "Polygon", square(lon - 0.003, lat - 0.003, 0.001), name="southwest"),
            feature("start", "Point", [lon, lat], yaw_deg=90.0),
        ],
    }


def test_the_shipped_lake_is_a_sane_course_about_its_datum():
    path = shipped_course("course_lake_geo")
    assert path.suffix == ".geojson"
    course = Course.from_yaml(path)
    assert course.datum == DATUM
    width, height = np.ptp(course.boundary, axis=0)
    assert 1000.0 < width < 2000.0 and 1500.0 < height < 3000.0  # the Aussenalster: about 1.3 km by 2.2 km
    assert 1.5e6 < shapely.area(shapely.polygons(course.boundary)) < 3.0e6
    assert np.hypot(*course.boundary.T).max() < 1500.0  # the datum lies in the middle of the lake
    assert course.target_names == ("north", "south")
    north, south = course.targets
    for target in course.targets:
        side_x, side_y = np.ptp(target, axis=0)
        assert 70.0 < side_x < 90.0 and 60.0 < side_y < 75.0  # 0.0012 deg of longitude by 0.0006 of latitude
    assert north[:, 1].min() > 400.0 and south[:, 1].max() < -700.0  # north of the datum, and south of it
    assert len(course.starts) == 3
    assert (course.distance_to_boundary(course.starts[:, :2]) > 300.0).all()  # starts well out on the water
    assert course.starts[:, 2] == pytest.approx([math.radians(-67.5)] * 3)


def test_geojson_positions_are_longitude_then_latitude_and_become_enu_metres():
    course = Course.from_dict(chart())
    assert course.datum == DATUM
    assert course.starts[0, :2] == pytest.approx([0.0, 0.0], abs=1e-9)  # the start sits on the datum
    assert course.starts[0, 2] == pytest.approx(math.pi / 2)  # yaw_deg as in the YAML form: ENU, 90 = north
    east = enu_of_geodetic(DATUM[0], DATUM[1] + 0.01, DATUM)[0]
    north = enu_of_geodetic(DATUM[0] + 0.01, DATUM[1], DATUM)[0]
    assert east[0] == pytest.approx(662.8, abs=1.0) and abs(east[1]) < 1.0  # a degree of longitude is 66.3 km here
    assert north[1] == pytest.approx(1113.0, abs=1.0) and north[0] == pytest.approx(0.0, abs=1e-6)
    ne = course.targets[0]
    lat, lon, _ = pymap3d.enu2geodetic(ne[:, 0], ne[:, 1], 0.0, DATUM[0], DATUM[1], 0.0)
    assert lon.min() == pytest.approx(DATUM[1] + 0.002, abs=1e-9)  # pymap3d's own inverse gives the chart back
    assert lat.min() == pytest.approx(DATUM[0] + 0.002, abs=1e-7)  # (the tangent plane drops below height 0)


def test_the_datum_round_trips_through_yaml_and_the_world_description(tmp_path):
    course = Course.from_dict(chart())
    data = course.to_dict()
    assert data["datum"] == {"lat_deg": DATUM[0], "lon_deg": DATUM[1]}
    assert Course.from_dict(data) == course
    path = tmp_path / "lake.yaml"
    path.write_text(yaml.safe_dump(data))
    assert Course.from_yaml(path) == course
    _, described = world_of(describe(WorldConfig(), course, ("teacher",)))
    assert described == course and described.datum == DATUM
    assert "datum" not in default_course().to_dict()  # a course without one has no key for it
    assert Course.from_dict({**data, "datum": {"lat_deg": 0.0, "lon_deg": 0.0}}) != course


def test_a_geojson_file_is_read_as_json(tmp_path):
    path = tmp_path / "lake.geojson"
    path.write_text(json.dumps(chart(), indent="\t"))  # tab indentation: valid JSON, not valid YAML
    assert Course.from_yaml(path) == Course.from_dict(chart())
    path.write_text("{not json")
    with pytest.raises(CourseError, match=rf"^{path}: cannot read the course \(Expecting property name"):
        Course.from_yaml(path)


def changed(edit) -> dict:
    data = copy.deepcopy(chart())
    edit(data)
    return data


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.pop("properties"), "needs properties.datum"),
    (lambda d: d["properties"]["datum"].pop("lon_deg"), "exactly lat_deg and lon_deg"),
    (lambda d: d["properties"]["datum"].update(lat_deg=91.0), "lat_deg = 91.0 lies outside -90.0..90.0 deg"),
    (lambda d: d["properties"]["datum"].update(lon_deg=float("nan")), "lon_deg must be a finite number"),
    (lambda d: d["properties"]["datum"].update(lat_deg=True), "lat_deg must be a finite number"),
    (lambda d: d["features"][0]["properties"].pop("role"), "feature 0 needs properties.role"),
    (lambda d: d["features"].append(copy.deepcopy(d["features"][0])), "exactly one area feature, got 2"),
    (lambda d: d["features"][0]["geometry"]["coordinates"].append(square(10.0, 53.566, 0.0001)[0]),
     "area: has 1 hole"),
    (lambda d: d["features"][0].update(geometry={"type": "Point", "coordinates": [10.0, 53.5]}),
     "area: expected a Polygon geometry, got 'Point'"),
    (lambda d: d["features"][1]["geometry"]["coordinates"][0][0].__setitem__(1, 95.0), "latitude -90..90 or longitude"),
    (lambda d: d["features"][1]["geometry"]["coordinates"][0][0].reverse(),  # [lat, lon]: thousands of km away
     "northeast reaches .* m from the datum"),
    (lambda d: d["features"][1]["geometry"]["coordinates"][0][0].__setitem__(0, "east"),
     re.escape("must be [longitude, latitude] numbers")),
    (lambda d: d["features"][2]["properties"].update(name="northeast"), "target 1 needs a name of its own"),
    (lambda d: d["features"][3]["properties"].update(yaw_deg="north"), "start 0: yaw_deg must be a finite"),
    (lambda d: d["features"].pop(3), "at least one start Point"),
    (lambda d: d["features"][2]["geometry"].update(coordinates=square(DATUM[1] + 0.006, DATUM[0], 0.001)),
     re.escape("target 1 (southwest): vertex 0 lies outside the navigable area")),
    (lambda d: d["features"][0]["geometry"].update(coordinates=square(9.0, 53.0, 2.0)),
     f"area reaches .* m from the datum \\(at most {MAX_DATUM_DISTANCE_M:.0f} m"),
])
def test_a_bad_chart_is_refused_naming_the_problem(edit, message):
    with pytest.raises(CourseError, match=message):
        Course.from_dict(changed(edit), source="lake")


def test_a_bad_datum_in_the_yaml_form_or_the_constructor_is_refused():
    data = default_course().to_dict()
    for datum, message in (([53.0, 10.0], "exactly lat_deg and lon_deg"),
                           ({"lat_deg": 53.0, "lon_deg": 181.0}, "lon_deg = 181.0 lies outside")):
        with pytest.raises(CourseError, match=message):
            Course.from_dict({**data, "datum": datum})
    course = default_course()
    with pytest.raises(CourseError, match="datum: expected"):
        Course(boundary=course.boundary, targets=course.targets, starts=course.starts, datum=(-95.0, 0.0))
