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
