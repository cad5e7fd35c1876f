"""The shipped parameter file holds every node's declared defaults (but the datum's NaN, which means the course's)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from sail_boat.nodes import nmea_node, odom_node, rudder_node, wind_node
import yaml

CONFIG = Path(__file__).resolve().parents[1] / "config" / "boat.yaml"


@pytest.mark.parametrize(("node_name", "module"), [("sail_nmea", nmea_node), ("sail_boat_odom", odom_node),
                                                   ("sail_boat_wind", wind_node), ("sail_rudder", rudder_node)])
def test_shipped_yaml_holds_the_declared_defaults(node_name, module):
    shipped = yaml.safe_load(CONFIG.read_text())[f"/**/{node_name}"]["ros__parameters"]
    declared = {s.name: s.default for s in module.SPECS}
    assert shipped == {k: v for k, v in declared.items() if not (isinstance(v, float) and math.isnan(v))}
    assert set(declared) - set(shipped) <= {"datum_lat_deg", "datum_lon_deg"}
