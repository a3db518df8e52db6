"""The safety guard in the graph: the vehicle ahead brakes at -6 m/s^2 from 25 m/s to a stop."""
import json

import pytest

from .conftest import REPO, ccc, unique_domain_id


@pytest.mark.parametrize("scenario, min_gap", [("emergency_brake", 2.5), ("emergency_brake_v2v", 4.0)])
def test_truck_stops_without_collision(tmp_path, scenario, min_gap):
    proc = ccc("run", str(REPO / "scenarios" / f"{scenario}.yaml"), "--bag", str(tmp_path / "bag"), "--json",
               "--domain-id", str(unique_domain_id()))
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads(proc.stdout)
    assert s["collision"] is False and s["min_gap_m"] > min_gap
    assert s["brake_max_n"] > 50_000          # it needed the service brakes, not only the engine brake


def test_without_the_guard_the_same_truck_collides(tmp_path):
    proc = ccc("run", str(REPO / "scenarios" / "emergency_brake.yaml"), "--bag", str(tmp_path / "bag"), "--json",
               "--no-guard", "--domain-id", str(unique_domain_id()))
    assert json.loads(proc.stdout)["collision"] is True
