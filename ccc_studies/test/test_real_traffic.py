"""The real-traffic report (:mod:`ccc_studies.real_traffic`) and the study harness's ``run_series`` on synthetic
data with known answers and on one excerpt of each real dataset."""
import math

import numpy as np
import pytest

from ccc_ros.perception.link_posterior import PlatoonSpacing
from ccc_ros.perception.pipeline import PipelineConfig
from ccc_ros.testing import lagged_follower, stepped_leader
from ccc_studies import real_traffic
from ccc_studies.perception_study import run_series

DT = 0.1
leader = stepped_leader


def follower(v, lag_s, tau=1.0):
    return lagged_follower(v, lag_s, DT, tau)


def synthetic_chain(n, observer_factor, t_end=170.0):
    """A chain at 20 m/s keeping the population spacing; broadcaster j at n cars ahead of the vehicle ahead
    (4 s per car of lag), the observer at observer_factor × the traffic's spacing."""
    t = np.arange(0, t_end, DT)
    vj = leader(t)
    spacing = PlatoonSpacing().spacing(20.0)
    gap = observer_factor * spacing - 4.5
    vi = follower(vj, 0.8 * n)
    series = {"t": t, "own": vi, "ahead": vi, "gap": np.full_like(t, gap),
              "dist": np.full_like(t, n * spacing + gap + 4.5), "vj": vj}
    return series, spacing


def test_pipeline_fuses_a_second_broadcaster_one_car_behind():
    """Through the whole pipeline (run_series with ``others``): an observer at 1.6 × the traffic's gap counts
    4 for n = 5 alone. One more broadcaster j + 1 (its segment to j is one spacing) is one traffic sample
    against the observer's one: it moves κ towards the traffic's and p(5) up, not yet to 5; with j + 2 too it
    counts 5."""
    series, spacing = synthetic_chain(5, 1.6)
    cfg = PipelineConfig(method="posterior", identify=False, ahead_length_m=4.5)
    alone = run_series(series, cfg)
    assert alone["causal_first_s"] is not None and alone["link_length"] == 4
    helpers = {h: {"dist": series["dist"] - (h - 1) * spacing, "vj": follower(series["vj"], 0.8 * (h - 1))}
               for h in (2, 3)}
    one = run_series(series, cfg, others={2: helpers[2]})
    assert one["link_length"] == 4 and 1.2 < one["kappa"] < 1.3 < alone["kappa"]
    two = run_series(series, cfg, others=helpers)
    assert two["link_length"] == 5 and two["kappa"] < one["kappa"]
    with pytest.raises(ValueError, match="others"):
        run_series(series, cfg, others={1: helpers[2]})


def test_hindsight_rules_copy_the_own_gap_or_use_the_traffic_scale():
    series, spacing = synthetic_chain(5, 1.4)
    case = {"series": series, "ahead_length": 4.5, "traffic_log_kappa": 0.0}
    # D / own spacing = 5 / 1.4 = 3.6 -> 4; the traffic's scale (1 = H_av) -> 5
    assert real_traffic.hindsight_link_lengths(case) == {"copy_own": 4, "traffic_known": 5}
    # the traffic scale of radar views at 20 m/s keeping 1.4 × and 0.9 × (l_av + H_av)
    steady = [{"gap": np.full(50, f * spacing - 4.5), "ahead": np.full(50, 20.0), "own": np.full(50, 20.0)}
              for f in (1.4, 0.9, 0.9)]
    assert real_traffic.traffic_log_kappa(steady, 4.5) == pytest.approx(math.log(0.9), abs=1e-9)
    steady[0]["own"][:] = 25.0                   # closing in at 5 m/s: not a steady sample, ignored
    assert math.isnan(real_traffic.traffic_log_kappa(steady[:1], 4.5))
    assert real_traffic.hindsight_link_lengths(case | {"traffic_log_kappa": math.nan})["traffic_known"] is None


# ------------------------------------------------------------------------------------------------- report
@pytest.mark.skipif(not (real_traffic.OPENACC.is_dir() and real_traffic.ROAD.is_dir()),
                    reason="needs ../shared/data/openacc and ../shared/data/ccc-road-experiments")
def test_report_pipeline_runs_on_one_excerpt_of_each_dataset(tmp_path):
    cases = real_traffic.all_cases(excerpt_s=120.0, limit=1)
    cases = [next(c for c in cases if c["dataset"] == ds) for ds in ("openacc", "road")]
    rows = real_traffic.run_report(cases, processes=1)
    # 2 cases × 2 methods × (true, control), the posterior with j + 1 heard too, the posterior without the
    # own gap as a traffic sample (learnt and uniform segment prior), and the hindsight rules
    # (and its control: v_j from another file, j + 1 the real one — a relayed false positive would show there)
    assert len(rows) == 2 * 2 * 2 + 2 + 2 + 2 + 2 + 2
    assert all(sum(r["kind"] == k for r in rows) == 2 for k in ("fused", "fused_control", "truck", "truck_uniform"))
    summary = real_traffic.summarise(rows)
    assert set(summary) == {f"{ds}/{m}" for ds in ("openacc", "road")
                            for m in ("paper", "posterior", "posterior, j + 1 heard too")}
    for s in summary.values():
        assert s["cases"] == 1 and s["controls"] == 1
    # the first OpenACC case (short gaps, n = 2): the posterior method finds it and counts 2
    post = next(r for r in rows if r["dataset"] == "openacc" and r["method"] == "posterior" and r["kind"] == "true")
    assert post["detected"] and post["link_length"] == 2 and post["delay_s"] <= 20.0
    # the helper j + 1 is one car behind j: with both heard, j's link length is still 2
    fused = next(r for r in rows if r["dataset"] == "openacc" and r["kind"] == "fused")
    assert fused["link_length"] == 2
    table = real_traffic.link_table(rows)
    assert table["openacc"]["all"]["cases"] == 1 and table["openacc"]["all"]["traffic_known"] == 1
    real_traffic.plot(summary, tmp_path / "p.png")
    assert (tmp_path / "p.png").stat().st_size > 10_000
    assert "openacc/posterior" in real_traffic.markdown(summary, rows)


@pytest.mark.skipif(not real_traffic.ROAD.is_dir(), reason="needs ../shared/data/ccc-road-experiments")
def test_the_road_runs_cav_observes_without_its_own_gap_as_a_traffic_sample():
    """The CAV of 8vehicles_2 (vehicle 7) keeps ≈ 1.7 × the traffic's spacing (its own CCC range policy). As
    observer of the leader (n = 5) the report runs it as the graph runs our CCC vehicle, its own spacing not
    a traffic sample, and counts 5; taken as a traffic sample, its long gap pulls the count to 3."""
    cases = real_traffic.all_cases()
    # the README's CAVs and nobody else (every OpenACC observer and every human one is a traffic sample)
    assert ({(c["file"], c["observer"]) for c in cases if c["observer_automated"]}
            == {("8vehicles_2.mat", 7), ("8vehicles_4.mat", 7), ("4vehicles_3.mat", 4)})
    case = next(c for c in cases if (c["file"], c["observer"], c["sender"]) == ("8vehicles_2.mat", 7, 1))
    assert case["n"] == 5
    assert real_traffic._job((case, "posterior", "true"))["link_length"] == 5
    as_human = real_traffic._job((case | {"observer_automated": False}, "posterior", "true"))
    assert as_human["link_length"] == 3


@pytest.mark.skipif(not real_traffic.OPENACC.is_dir(), reason="needs ../shared/data/openacc")
def test_every_car_broadcasting_fuses_the_chain_of_a_real_platoon():
    """medium_setting_dynamic_part8, first 200 s: the last car (5) hears cars 1-3 (n = 3, 2, 1) besides its radar
    target; as a CCC truck (own gap not a sample, learnt penetration) it counts every one right, and is right
    all the time after each link's detection."""
    cases = [c for c in real_traffic.chain_cases(excerpt_s=200.0) if c["file"] == "medium_setting_dynamic_part8.csv"]
    assert [c["n"] for c in cases] == [{1: 3, 2: 2, 3: 1}]
    rows = real_traffic.run_chains(cases, processes=1, variants=(("learnt", False),))
    (row,) = rows
    assert row["broadcasters"] == row["detected"] == row["final_right"] == 3
    assert row["time_right"] == pytest.approx(1.0) and row["right_while_causal"] == pytest.approx(1.0)
    assert {s: p["link_length"] for s, p in row["per_sender"].items()} == {1: 3, 2: 2, 3: 1}
    text = "\n".join(real_traffic.chain_markdown(rows))
    assert "| openacc | medium_setting_dynamic_part8.csv | 5 | 3 | 3 | – | – | – | 3/3, 100 % (100 %) |" in text


def test_link_metrics_separate_a_dropped_link_from_a_wrong_link_length():
    """Detected at t = 2, one wrong n̂ (3) at t = 4, dropped at t = 5-6, right again from t = 7."""
    t = np.arange(10.0)
    causal = np.array([0, 0, 1, 1, 1, 0, 0, 1, 1, 1], bool)
    nhat = np.array([0, 0, 2, 2, 3, 0, 0, 2, 2, 2])
    m = real_traffic.link_metrics(t, causal, nhat, 2)
    assert m["link_length"] == 2 and m["link_correct"]
    assert m["correct_fraction"] == pytest.approx(5 / 8)       # the drop counts as wrong
    assert m["correct_while_causal"] == pytest.approx(5 / 6)   # the link length alone
    assert m["settle_s"] == pytest.approx(5.0)                 # from t = 2 to the last right stretch at t = 7
    assert m["settle_causal_s"] == pytest.approx(5.0)          # the wrong n̂ at t = 4: next causal tick t = 7
    dropped_only = real_traffic.link_metrics(t, causal, np.where(causal, 2, 0), 2)
    assert dropped_only["settle_s"] == pytest.approx(5.0) and dropped_only["settle_causal_s"] == 0.0
    ends_wrong = real_traffic.link_metrics(t, causal, np.where(t == 9, 3, np.where(causal, 2, 0)), 2)
    assert ends_wrong["settle_s"] is None and ends_wrong["settle_causal_s"] is None
    never = real_traffic.link_metrics(t, np.zeros(10, bool), np.zeros(10, int), 2)
    assert never["correct_fraction"] == 0.0 and never["correct_while_causal"] is None and never["settle_s"] is None
    assert never["settle_causal_s"] is None
