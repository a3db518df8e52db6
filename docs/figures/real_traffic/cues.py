"""The link-length cues measured on every real-traffic case (docs/perception.md §6, "Other cues").

    python docs/figures/real_traffic/cues.py

Per case (observer k, broadcaster j, n = (k − 1) − j, the report's cases): on the quasi-steady samples, the
spacing ratio D / (n (l_av + H_av(v))) with D = s_j − s_i; the lag T of v_i behind v_j (peak of the Pearson
correlation of the 1 s-smoothed accelerations over 0.3-15 s); then per dataset the log-sds of the spacing ratio
and of the per-car lag T/n, their correlation, the spread of the best linear combination of the two, the
spread of (D − v T)/n, and the per-car intercept of a regression of D on v.
"""
import numpy as np

from ccc_studies import real_traffic as rt
from ccc_ros.perception.link_length import population_spacing
from ccc_ros.perception.link_posterior import LinkPosteriorConfig
from ccc_ros.perception.significance import hold_previous, normalised_acceleration

C = LinkPosteriorConfig()


def acceleration(v, smooth=10):
    """The detector's own acceleration signal (lost samples held, differenced, 1 s moving average); its
    normalisation does not change a Pearson correlation."""
    return normalised_acceleration(hold_previous(np.asarray(v, float)), 0.1, smooth)


def case_cues(c):
    s, n = c["series"], c["n"]
    d = s["dist"] - s["gap"] - c["ahead_length"]
    vi, vj = s["ahead"], s["vj"]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(d) & C.quasi_steady(vj, vi)
    if ok.sum() < 50:
        return None
    v = 0.5 * (vi + vj)[ok]
    D = float(np.median(d[ok]))
    ai, aj = acceleration(vi), acceleration(vj)
    if ai is None or aj is None:
        return None
    r = [np.corrcoef(ai[L:], aj[:-L])[0, 1] for L in range(3, 151)]
    if not np.isfinite(np.nanmax(r)) or np.nanmax(r) < 0.4:
        return None
    T = (3 + int(np.nanargmax(r))) * 0.1
    vm = float(np.median(v))
    intercept = np.polyfit(v, d[ok], 1)[1]
    return {"ratio": D / n / population_spacing(vm, C.l_av_m), "lag_per_car": T / n, "jam": (D - vm * T) / n,
            "intercept_per_car": intercept / n, "v5": np.percentile(v, 5), "v95": np.percentile(v, 95)}


def main():
    cues = {}
    for c in rt.all_cases():
        q = case_cues(c)
        if q is not None:
            cues.setdefault(c["dataset"], []).append(q)
    for ds, qs in cues.items():
        x = np.log([q["ratio"] for q in qs])
        y = np.log([q["lag_per_car"] for q in qs])
        cov = np.cov(x, y, bias=True)
        w = (cov[1, 1] - cov[0, 1]) / (cov[0, 0] + cov[1, 1] - 2 * cov[0, 1])
        best = np.sqrt(w * w * cov[0, 0] + (1 - w) ** 2 * cov[1, 1] + 2 * w * (1 - w) * cov[0, 1])
        jam = [q["jam"] for q in qs]
        ic = [q["intercept_per_car"] for q in qs]
        print(f"{ds}: {len(qs)} cases with a lag (peak r >= 0.4)")
        print(f"  log-sd spacing ratio {x.std():.3f}, per-car lag {y.std():.3f}, correlation {np.corrcoef(x, y)[0, 1]:.2f}; "
              f"best combination (weight {w:.2f} on the spacing) {best:.3f}")
        print(f"  (D - v T)/n: {min(jam):.1f} ... {max(jam):.1f} m; regression intercept per car "
              f"{min(ic):.1f} ... {max(ic):.1f} m; quasi-steady speeds p5-p95 "
              f"{np.median([q['v5'] for q in qs]):.1f}-{np.median([q['v95'] for q in qs]):.1f} m/s (medians)")


if __name__ == "__main__":
    main()
