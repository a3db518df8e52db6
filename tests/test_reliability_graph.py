"""The safety guard in the graph: the vehicle ahead brakes at -6 m/s^2 from 25 m/s to a stop."""
import json

import pytest

from .conftest import REPO, ccc_parallel, unique_domain_id

RUNS = {"emergency_brake": ("emergency_brake", []), "emergency_brake_v2v": ("emergency_brake_v2v", []),
        "no_guard": ("emergency_brake", ["--no-guard"])}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The three runs, two graphs at a time."""
    tmp = tmp_path_factory.mktemp("reliability")
    return ccc_parallel({key: ("run", str(REPO / "scenarios" / f"{scenario}.yaml"), "--bag", str(tmp / key),
                               "--json", *extra, "--domain-id", str(unique_domain_id()))
                         for key, (scenario, extra) in RUNS.items()})


@pytest.mark.parametrize("scenario, min_gap", [("emergency_brake", 2.5), ("emergency_brake_v2v", 4.0)])
def test_truck_stops_without_collision(runs, scenario, min_gap):
    proc = runs[scenario]
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads(proc.stdout)
    assert s["collision"] is False and s["min_gap_m"] > min_gap
    assert s["brake_max_n"] > 50_000          # it needed the service brakes, not only the engine brake


def test_without_the_guard_the_same_truck_collides(runs):
    assert json.loads(runs["no_guard"].stdout)["collision"] is True


def test_a_collision_exits_1_and_progress_tracks_the_min_gap(runs):
    """The exit-code rule (a safety failure is 1) and ``ccc run``'s progress on stderr (not a terminal here: one
    line per 10 % of the 40 s, at most 11, the last at 100 % with the summary's min gap)."""
    assert runs["no_guard"].returncode == 1, runs["no_guard"].stderr[-2000:]
    for key in ("no_guard", "emergency_brake"):
        summary = json.loads(runs[key].stdout)
        lines = [line for line in runs[key].stderr.splitlines() if line.startswith("ccc run: ") and " % (" in line]
        percents = [int(line.split(" % (")[0].split()[-1]) for line in lines]
        assert 2 <= len(lines) <= 11 and percents == sorted(set(percents)), lines
        assert lines[-1].startswith("ccc run: 100 % (40.0/40.0 sim s), x"), lines
        assert lines[-1].endswith(f", min gap {summary['min_gap_m']:.2f} m"), (lines[-1], summary["min_gap_m"])
    assert json.loads(runs["no_guard"].stdout)["min_gap_m"] < 0 < json.loads(runs["emergency_brake"].stdout)["min_gap_m"]
