"""Detector-only sweep over every real-traffic case (the numbers of docs/perception.md §6 and significance.py).

    python docs/figures/real_traffic/detector_sweep.py "{}" "{'min_wave_speed_mps': -5.0}" "{'drop_after': 40}"

Each argument is a dict of SignificanceConfig settings (over the defaults). Per dataset: true links found,
found within 20 s of the first informative change, the mean fraction of time flagged after the first flag
(persistence), false-positive control pairs (v_j from another file), and a cut-out: 30 s after a true link's
first flag v_j becomes the control's (an unrelated vehicle at the same distance), how many of those links are
dropped for good before the file ends and the median time that took (a link never dropped counts as inf; an
unrelated v_j that stays steady holds the decision, as a steady leader does). The link posterior is not run.
The committed sweeps ran w_min -inf/-8/-5/-3/-2/-1/0 (with the default then, -inf), drop_after 20/40 and a
spread-scaled mismatch limit (an experimental setting, not kept in the code); on 2026-12-18 the keep rule:
"{}" against "{'keep_alpha': 0.001, 'keep_max_speed_mismatch_mps': 1.5, 'keep_lag_tolerance_s': 0.0}" (off),
and the variants "{'keep_lag_tolerance_s': 1.0, 'keep_max_speed_mismatch_mps': 1.5}",
"{'keep_max_speed_mismatch_mps': 1.5}", "{'keep_alpha': 0.2, 'keep_lag_tolerance_s': 15.0}", "{'drop_after': 20}".
"""
import ast
import sys

import numpy as np
from multiprocessing import Pool

from ccc_studies import real_traffic as rt
from ccc_ros.perception.significance import SignificanceDetector, SignificanceConfig
CASES = rt.all_cases()
CUT_OUT_AFTER_S = 30.0


def flags_of(s, d, kw):
    det = SignificanceDetector(SignificanceConfig(**kw))
    flags = np.zeros(len(s['t']), bool)
    for m in range(len(s['t'])):
        ok = np.isfinite(s['vj'][m])
        flags[m] = det.update(s['ahead'][m], s['vj'][m] if ok else np.nan, d[m] if ok else np.nan).indicator
    return flags


def run(a):
    ci, kind, kw = a
    c = CASES[ci]
    s = rt.control_series(c) if kind == 'control' else c['series']
    d = s['dist'] - s['gap'] - c['ahead_length']
    flags = flags_of(s, d, kw)
    on = np.flatnonzero(flags)
    first = float(s['t'][on[0]]) if len(on) else None
    inf = rt.first_informative_s(s['t'], s['vj'])
    pers = float(flags[on[0]:].mean()) if len(on) else 0.0
    cut = None
    if kind == 'true' and len(on):
        # a cut-out: CUT_OUT_AFTER_S after the first flag v_j becomes the control's (an unrelated vehicle at the
        # same distance); the time until the flag is down for good (inf if it never is, or the file ends first)
        m0 = on[0] + int(round(CUT_OUT_AFTER_S / 0.1))
        if m0 < len(s['t']):
            spliced = dict(s, vj=np.concatenate([s['vj'][:m0], rt.control_series(c)['vj'][m0:]]))
            f2 = flags_of(spliced, d, kw)
            up = np.flatnonzero(f2[m0:])
            cut = float(s['t'][m0 + up[-1] + 1] - s['t'][m0]) if len(up) and m0 + up[-1] + 1 < len(s['t']) else (
                0.0 if not len(up) else np.inf)
    return c['dataset'], kind, first, (first - inf) if (first is not None and inf is not None) else None, pers, cut
if __name__ == '__main__':

    grid = [ast.literal_eval(a) for a in sys.argv[1:]]
    with Pool(2) as p:
        for kw in grid:
            res = p.map(run, [(i, k, kw) for i in range(len(CASES)) for k in ('true', 'control')], chunksize=4)
            line = []
            for ds in ('openacc', 'road'):
                tr = [r for r in res if r[0] == ds and r[1] == 'true']
                ct = [r for r in res if r[0] == ds and r[1] == 'control']
                cuts = np.array([r[5] for r in tr if r[5] is not None])
                line.append(f"{ds}: found {sum(r[2] is not None for r in tr)}/{len(tr)} within20 {sum(1 for r in tr if r[3] is not None and r[3] <= 20)} persist {np.mean([r[4] for r in tr]):.2f} FP {sum(r[2] is not None for r in ct)}/{len(ct)}"
                            f" cut-out dropped {np.isfinite(cuts).sum()}/{len(cuts)} median {np.median(cuts):.0f} s")
            print(kw, ' | '.join(line), flush=True)
