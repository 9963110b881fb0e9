"""The same mission at 10:00 and 18:00 on a weekday and on a Sunday, on the real central Helsinki data, with the
real zone EFP50 (Kruununhaka) given a schedule: an ED-269 file the test writes from the zone's geometry in
``../shared/data/finland/zones_prohibited_restricted.geojson`` (never a committed copy).

The schedule: weekdays 08:00-17:00 and weekends 17:00-21:00, Helsinki time (written in UTC as the ED-269 time type
wants it: 06:00Z-15:00Z and 15:00Z-19:00Z in December). The mission flies from Kaisaniemi to the Market Square, a
straight line across the zone: at 10:00 on Wednesday 23 December and at 18:00 on Sunday 27 December the zone is
active and the route goes round it; at 18:00 on the Wednesday and 10:00 on the Sunday it flies through.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely

from bvlos.workflow.area_plan import build_plan_stages, plan_missions
from conftest import real_data_dir

pytestmark = pytest.mark.realdata

HELSINKI = dt.timezone(dt.timedelta(hours=2))  # EET, December
SCHEDULE = [
    {"day": ["MON", "TUE", "WED", "THU", "FRI"], "startTime": "06:00:00.00Z", "endTime": "15:00:00.00Z"},
    {"day": ["SAT", "SUN"], "startTime": "15:00:00.00Z", "endTime": "19:00:00.00Z"},
]


def efp50(real_data: Path) -> dict:
    doc = json.loads((real_data / "finland" / "zones_prohibited_restricted.geojson").read_text())
    (feature,) = [f for f in doc["features"] if f.get("id") == "EFP50"]
    return feature["geometry"]


def write_area(folder: Path, real_data: Path) -> Path:
    zone = {
        "identifier": "EFP50", "country": "FIN", "name": "Kruununhaka", "type": "COMMON", "restriction": "PROHIBITED",
        "reason": ["OTHER"], "applicability": [{"permanent": "NO", "schedule": SCHEDULE}],
        "zoneAuthority": [{"name": "Traficom", "purpose": "AUTHORIZATION"}],
        "geometry": [{
            "uomDimensions": "M", "lowerLimit": 0, "lowerVerticalReference": "AGL", "upperLimit": 150,
            "upperVerticalReference": "AGL", "horizontalProjection": efp50(real_data),
        }],
    }  # fmt: skip
    (folder / "efp50.json").write_text(json.dumps({"title": "EFP50 with a schedule", "features": [zone]}))
    d = real_data.resolve()
    path = folder / "kruununhaka.toml"
    path.write_text(f"""\
name = "kruununhaka"
bbox = [24.940, 60.1640, 24.9580, 60.1790]
cell_size_m = 10
ceiling_m = 120
[flight]
preset = "operational"
[sources]
buildings = "{d}/helsinki/helsinki_centre_large.osm.pbf"
towers = ["{d}/helsinki/opencellid_helsinki_centre.csv"]
population = "{d}/helsinki/population_hsy_2015_250m_epsg3879.tif"
no_fly = ["efp50.json"]
[sources.attribution]
no_fly = "Traficom drone zones (the geometry of EFP50), with a made-up schedule"
[towers]
radio = ["LTE"]
cluster_radius_m = 6
[link]
model = "physical"
environment = "urban"
sensitivity_dbm = -100
max_towers = 4
[handover]
model = "link"
[[missions]]
name = "kaisaniemi-to-market-square"
start = [24.952667, 60.177670, 40]
goal = [24.952777, 60.166674, 60]
""")
    return path


@pytest.fixture(scope="module")
def data() -> Path:
    found = real_data_dir()
    if found is None:
        pytest.skip("real map data not found: set BVLOS_REAL_DATA or place shared/data beside the project")
    return found


@pytest.fixture(scope="module")
def stages(data: Path, tmp_path_factory: pytest.TempPathFactory):
    return build_plan_stages(write_area(tmp_path_factory.mktemp("kruununhaka"), data))


def inside_zone_m(result, grid, zone: shapely.Geometry) -> float:
    """The length of the flown line's plan view inside the zone, metres (in the grid's CRS)."""
    lon, lat = grid.to_lonlat(result.flown.points[:, 0], result.flown.points[:, 1])
    line = shapely.LineString(np.column_stack([lon, lat]))
    from pyproj import Transformer

    t = Transformer.from_crs("EPSG:4326", grid.crs, always_xy=True)
    projected = shapely.transform(shapely.intersection(line, zone), lambda xy: np.column_stack(t.transform(*xy.T)))
    return float(projected.length)


@pytest.mark.parametrize(
    ("when", "active"),
    [
        (dt.datetime(2026, 12, 23, 10, 0, tzinfo=HELSINKI), True),  # Wednesday morning
        (dt.datetime(2026, 12, 23, 18, 0, tzinfo=HELSINKI), False),  # Wednesday evening
        (dt.datetime(2026, 12, 27, 10, 0, tzinfo=HELSINKI), False),  # Sunday morning
        (dt.datetime(2026, 12, 27, 18, 0, tzinfo=HELSINKI), True),  # Sunday evening
    ],
)
def test_the_route_follows_the_schedule(stages, data: Path, when: dt.datetime, active: bool) -> None:
    (result,) = plan_missions(replace(stages, at=when))
    assert result.status == "ok", result.reason
    zone = shapely.geometry.shape(efp50(data))
    inside = inside_zone_m(result, stages.area.grid, zone)
    if active:
        assert inside == 0.0
        assert result.time is not None and result.time.always == (0,)  # active over the whole flight
    else:
        assert inside > 500.0  # straight across the zone, about 700 m of it
        assert result.time is not None and result.time.always == () and result.time.switching == ()
    assert result.departure == when and result.arrival is not None
    assert 60 < (result.arrival - when).total_seconds() < 600


def test_the_zone_closing_during_the_flight(stages, data: Path) -> None:
    """At 16:59 on the Wednesday the zone closes a minute after the take-off (plus the 60 s buffer): the
    time-aware search runs, and the flown line enters the zone only once it has been closed for 60 s."""
    when = dt.datetime(2026, 12, 23, 16, 59, tzinfo=HELSINKI)
    (result,) = plan_missions(replace(stages, at=when))
    assert result.status == "ok", result.reason
    assert result.time is not None and result.time.switching == (0,)
    assert result.time_s is not None and len(result.time_s) == len(result.flown.points)
    assert result.zone_passes  # it does cross the zone, once closed
    for p in result.zone_passes:  # crossed after 17:00 + 60 s
        assert "Kruununhaka" in p.subject and p.t_in_s >= 120.0 - 1e-6
        assert p.previous_margin_s is not None and p.previous_margin_s >= 60.0 - 1e-6
