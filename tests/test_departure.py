"""A mission's departure (``[[missions]] departure``, ``bvlos route --at``) and the ``[flight]`` time keys: what is
read, and what is refused with one line and exit 2."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pytest

from bvlos.cli import EXIT_INPUT, main
from bvlos.config.departure import departure_time
from bvlos.errors import InputError
from bvlos.io.area import read_area
from conftest import OK_MISSION, write_small_area
from test_area import SOURCES, write_area

MISSION = '[[missions]]\nname = "hop"\nstart = [24.94, 60.17, 50]\ngoal = [24.941, 60.171, 50]\n'


def test_an_offset_datetime_is_the_departure(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables=SOURCES + MISSION + "departure = 2026-12-24T10:00:00+02:00\n")
    got = read_area(path).missions[0].departure
    assert got == dt.datetime(2026, 12, 24, 8, 0, tzinfo=dt.UTC)
    assert got is not None and got.utcoffset() == dt.timedelta(hours=2)  # its own offset kept for the outputs


def test_rfc3339_text_is_read_too(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables=SOURCES + MISSION + 'departure = "2026-12-24T08:00:00Z"\n')
    assert read_area(path).missions[0].departure == dt.datetime(2026, 12, 24, 8, 0, tzinfo=dt.UTC)


def test_no_departure_is_none(tmp_path: Path) -> None:
    assert read_area(write_area(tmp_path, tables=SOURCES + MISSION)).missions[0].departure is None


@pytest.mark.parametrize(
    ("value", "text"),
    [
        ("2026-12-24T10:00:00", "has no offset from UTC"),  # a TOML local datetime
        ("2026-12-24", "is a date"),  # a TOML local date
        ("10:00:00", "is a time of day"),  # a TOML local time
        ('"tomorrow"', "is not a time"),
        ('"2026-12-24"', "is a date without a time"),
    ],
)
def test_a_departure_without_an_offset_is_refused(tmp_path: Path, value: str, text: str) -> None:
    path = write_area(tmp_path, tables=SOURCES + MISSION + f"departure = {value}\n")
    with pytest.raises(InputError, match=rf"key 'missions\[0\]\.departure' \(mission 'hop'\): .*{text}"):
        read_area(path)


def test_departure_time_keeps_the_instant() -> None:
    a = departure_time("2026-06-21T23:30:00-04:00")
    assert a == dt.datetime(2026, 6, 22, 3, 30, tzinfo=dt.UTC)


def test_flight_time_keys(tmp_path: Path) -> None:
    path = write_area(tmp_path, tables="[flight]\nmax_wait_min = 15\nzone_time_buffer_s = 30\n" + SOURCES)
    flight = read_area(path).flight
    assert (flight.max_wait_min, flight.zone_time_buffer_s) == (15.0, 30.0)
    assert not flight.operational  # the time keys are no rule of the paper's model
    bad = write_area(tmp_path, tables="[flight]\nzone_time_buffer_s = -1\n" + SOURCES)
    with pytest.raises(InputError, match="zone_time_buffer_s = -1.0 must be a number ≥ 0"):
        read_area(bad)


def test_at_without_an_offset_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    area = write_small_area(tmp_path / "src", [OK_MISSION])
    assert main(["route", str(area), "--out", str(tmp_path / "o"), "--at", "2026-12-24T10:00"]) == EXIT_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--at" in err[0] and "has no offset from UTC" in err[0], err
    assert not (tmp_path / "o").exists()
