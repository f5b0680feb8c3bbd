"""Progress lines of long work (sweeps, reports): done of total and the rest at the pace so far."""

from __future__ import annotations

from allibot.core.progress import format_done, format_duration


def test_the_rest_is_estimated_from_the_mean_pace_so_far():
    assert format_done(3, 10, 45.0, "jobs done") == "3/10 jobs done, about 1 min 45 s left"
    assert format_done(10, 10, 150.0, "jobs done") == "10/10 jobs done"  # nothing left to estimate
    assert format_done(0, 4, 2.0, "figures drawn") == "0/4 figures drawn"  # no pace yet


def test_durations_read_in_the_largest_sensible_units():
    assert [format_duration(s) for s in (4.4, 59.6, 125, 3 * 3600 + 7 * 60 + 30)] == [
        "4 s",
        "1 min 00 s",
        "2 min 05 s",
        "3 h 07 min",
    ]
