"""A synthetic road-experiment .mat with known answers (the layout of ../shared/data/ccc-road-experiments), for the
reader's unit tests and the replay test of an imported road bag."""
import numpy as np
import scipy.io as sio


def cells(arrs):
    c = np.empty(len(arrs), dtype=object)
    for i, a in enumerate(arrs):
        c[i] = np.asarray(a, float)
    return c


def platoon_mat(tmp_path, lose=(), nan_arc=(), name="p.mat"):
    """3 vehicles at 10 m/s, 20 m apart (arc), hdwy = 15 m; ``lose``: (vehicle index0, sample) packets lost;
    ``nan_arc``: (vehicle index0, sample) with arc NaN."""
    t = np.round(np.arange(0, 10.0001, 0.1), 1)
    times, arcs, vels, accs, tcoms, hdwys = [], [], [], [], [], []
    for k in range(3):
        keep = np.array([(k, i) not in lose for i in range(len(t))])
        tk = t[keep]
        arc = 10.0 * tk - 20.0 * k
        for (kk, i) in nan_arc:
            if kk == k:
                arc[np.flatnonzero(np.isclose(tk, t[i]))] = np.nan
        times.append(tk)
        arcs.append(arc)
        vels.append(np.full(len(tk), 10.0))
        accs.append(np.zeros(len(tk)))
        if k == 0:
            tcoms.append(tk)
            hdwys.append(np.zeros(len(tk)))
        else:
            tc = np.intersect1d(np.round(tk, 1), np.round(times[k - 1], 1))
            tcoms.append(tc)
            hdwys.append(np.full(len(tc), 15.0))
    p = tmp_path / name
    sio.savemat(p, {"time": cells(times), "arc": cells(arcs), "vel": cells(vels), "acc": cells(accs),
                    "encons": cells(accs), "tCom": cells(tcoms), "hdwy": cells(hdwys),
                    "colours": np.eye(3)})
    return str(p), t
