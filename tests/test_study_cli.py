"""``ccc study degraded-v2v``: the sweep through its command line, with perception-chosen links."""
import json

from .conftest import REPO, ccc


def test_the_degraded_v2v_sweep_runs_perception_mode_and_writes_its_outputs(tmp_path):
    out = tmp_path / "study"
    proc = ccc("study", "degraded-v2v", str(REPO / "scenarios" / "default.yaml"), "--links", "perception",
               "--loss", "0.0", "0.9", "--latency", "0.4", "--duration", "60", "--jobs", "1", "--out", str(out),
               timeout=420)      # four 60 s perception points one after the other, and a local cluster's start
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    rows = results["results"]
    assert results["failed_points"] == [] and len(rows) == 4 and {r["links"] for r in rows} == {"perception"}
    by = {(r["model"], r["loss"]): r for r in rows}
    # 0.4 s of latency: both slots filled once perception has found their senders (40.5 s into the profile);
    # 90 % loss: nothing detected in 60 s, the truck on radar alone
    for model in ("bernoulli", "gilbert_elliott"):
        assert [(a["link_length"], a["sender"]) for a in by[(model, 0.0)]["perception_assignments"]] == [(2, 2), (3, 1)]
        assert by[(model, 0.9)].get("perception_assignments", []) == []
        assert by[(model, 0.9)]["time_in_fallback_s"] == 60.0 and not by[(model, 0.9)]["collision"]
    assert (out / "table.md").read_text().count("default (perception)") == 4
    assert (out / "heatmap_default.png").stat().st_size > 10_000
    bad = ccc("study", "degraded-v2v", "--links", "telepathy")
    assert bad.returncode == 2 and "--links" in bad.stderr
