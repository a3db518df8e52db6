"""The truck's gains at run time: redesign when the link set changes, blend, hold, fall back; the certificate.

:class:`GainSchedule` is called by :class:`~ccc_ros.planning.planner.CCCPlanner` every step with the links the
law has now. It keeps a *link set* (which link lengths carry a sender, their delays, V'(h*) of the speed); a new
set is adopted only after it has held for ``settle_s`` (a set that flips back within that time never costs a
switch: hysteresis), then designed (:func:`~ccc_ros.planning.design.design_gains`, cached by set) and the gains
move linearly from the old to the new ones over ``blend_s`` (no step in u_d from a gain change). Without a
certified design the links get their configured gains; without V2V the predecessor-only gains. A filled slot
outside the adopted set has gain 0 (its sender's term enters only with a design that includes it).

The :class:`Certificate` says what the gains in use are known to do: ``certified`` (designed, certified over
the prior, and the prior validated on the data), ``unverified`` (designed and certified over the prior, but the
model not validated on the data) or ``uncertified`` (configured or predecessor-only gains, or gains on the way
to a design that do not certify: during a blend the certificate is the blended gains'). The data validate
the prior when the identifier's model of every linked sender is consistent with it
(:func:`~ccc_ros.planning.design.validate_model`: prediction RMS below the prior's physics bound, gain inside
the prior's envelope where traffic has energy); with one vehicle in between the certificate also evaluates the
truck's |G| with that vehicle replaced by the fitted model (:func:`~ccc_ros.planning.design.fitted_peak`) and
says so in ``model``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field


from .design import (Design, DesignError, DesignLink, DesignProblem, FittedModel, HumanPrior, certify,
                     design_gains, fitted_peak, validate_model, vprime_at_speed)
from .design import model_error_limit as prior_error_limit

RADAR_SOURCE = -1
# V'(h*) is kept to 0.1 in the link set; the same links are redesigned only once V' moved by more than one such
# step from the adopted design's, so a speed that hovers at a rounding edge does not flip the gains every second
# (part4 of the OpenACC files: V' 1.3 <-> 1.4 every 1-2 s switched between a design and the configured gains).
VPRIME_HYSTERESIS = 0.15
EMPTY_SOURCE = -2
# _design_for while its design runs in the background (GainSchedule designer): the gains in use stay
PENDING = object()


@dataclass
class Certificate:
    """What the gains in use are known to do (published every second)."""

    time: float
    state: str                      # certified | unverified | uncertified
    plant_stable: bool
    string_stable: bool
    peak_gain: float
    peak_omega: float
    delay_margin_s: float
    margin: float                   # -(string field): > 0 string stable with that margin
    model: str
    model_error: float              # the identifier's prediction RMS [m/s] lately (NaN: none)
    age_s: float                    # since the design in use was made
    gains: dict = field(default_factory=dict)
    links: list = field(default_factory=list)
    reasons: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return dict(vars(self))


class GainSchedule:
    """Gains per planner link index from the current link set (see the module docstring).

    Args:
        configured: (alpha, beta) per planner link index, the scenario's gains.
        predecessor_only: (alpha, beta) of the radar link when no V2V link is in use.
        range_policy: (v_max, h_st, h_go) of the truck (V'(h*) of its speed).
        exec_lag: the execution level's lag [s] (added to every delay in the design).
        settle_s: a new link set is adopted once it held this long (hysteresis).
        blend_s: old -> new gains over this long.
        redesign_s: at most one redesign per this period for a drifting V' / delays of the same set.
        model_error_limit: [m/s] the model counts as validated only while the identifier's prediction RMS
            for every linked sender is at most this (default: the prior's physics bound,
            :func:`~ccc_ros.planning.design.model_error_limit`), besides its gain check.
        prior: the model of the vehicles in between.
        design_near_configured: designs stay near the configured gains once they meet the target margin
            (:attr:`~ccc_ros.planning.design.DesignProblem.reference`).
        designer: where a design runs. None: inside the step that needs it (lockstep and in process: the run
            does not depend on the design's wall time). An executor (``concurrent.futures``): there, while the
            steps go on with the gains in use; the new link set is adopted at the first step after its design
            is done (real time: a design on a loaded machine takes longer than a plan may be late).
    """

    def __init__(self, configured: dict[int, tuple[float, float]], predecessor_only: tuple[float, float],
                 range_policy: tuple[float, float, float], exec_lag: float = 0.1, settle_s: float = 1.0,
                 blend_s: float = 1.0, redesign_s: float = 1.0, model_error_limit: float | None = None,
                 prior: HumanPrior = HumanPrior(), design_kwargs: dict | None = None,
                 design_near_configured: bool = True, designer=None) -> None:
        for name, v in (("settle_s", settle_s), ("blend_s", blend_s), ("redesign_s", redesign_s)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: {v!r} must be >= 0 s")
        if blend_s < 1.0:
            raise ValueError(f"blend_s: {blend_s!r} must be >= 1 s (no step in u_d)")
        self.configured = dict(configured)
        self.predecessor_only = predecessor_only
        self.rp = range_policy
        self.exec_lag, self.settle_s, self.blend_s, self.redesign_s = exec_lag, settle_s, blend_s, redesign_s
        self.model_error_limit = prior_error_limit(prior) if model_error_limit is None else model_error_limit
        self.prior = prior
        self.design_near_configured = design_near_configured
        self.design_kwargs = design_kwargs or {}
        self._cache: dict[tuple, Design] = {}
        self.designer = designer
        self._pending: dict[tuple, object] = {}       # cache key -> Future of its design (with a designer)
        self._candidate: tuple | None = None
        self._candidate_since = -math.inf
        self._adopted: tuple | None = None
        self._adopted_at = -math.inf
        self._design: Design | None = None
        self._from: dict[int, tuple[float, float]] = {}
        self._to: dict[int, tuple[float, float]] = {}
        self._blend_t0 = -math.inf
        self._in_use = False                          # an update gave gains (a later adoption blends from them)
        self._last_design_t = -math.inf
        self.model_errors: dict[int, float] = {}      # sender -> identifier prediction RMS [m/s]
        self.models: dict[int, tuple] = {}            # sender -> (a, b, dt) of its identifier model (5.27)
        self._checks: dict[tuple, object] = {}
        self._blend_certs: dict[tuple, Design] = {}   # gains in use during a blend -> their certificate
        self.designs = 0
        self.switches = 0
        self.events: list[dict] = []
        self.design_times: list[float] = []

    # ---- inputs ---------------------------------------------------------------------------------
    def observe_model_error(self, sender: int, rms: float, model_a=(), model_b=(), dt: float = 0.1) -> None:
        """The identifier's prediction RMS for ``sender``'s model (NaN / negative: no model) and the model
        (5.27) itself (empty: none yet)."""
        self.model_errors[int(sender)] = float(rms) if math.isfinite(rms) and rms >= 0 else math.nan
        self.models[int(sender)] = (tuple(float(v) for v in model_a), tuple(float(v) for v in model_b), float(dt))

    def model_checks(self) -> list:
        """:class:`~ccc_ros.planning.design.ModelCheck` of every V2V sender of the adopted link set."""
        if not self._adopted:
            return []
        out = []
        vp = self._adopted[1]
        for _, n, _, sender in self._adopted[0]:
            if n <= 1:
                continue
            a, b, dt = self.models.get(sender, ((), (), 0.1))
            rms = self.model_errors.get(sender, math.nan)
            key = (sender, n, a, b, dt, rms, vp)
            if key not in self._checks:
                model = FittedModel(sender, n, a, b, dt, rms)
                check = validate_model(model, self.prior, max(vp, 1e-3), rms_limit=self.model_error_limit)
                if len(self._checks) > 256:
                    self._checks.clear()
                self._checks[key] = (check, model)
            out.append(self._checks[key])
        return out

    # ---- the link set ---------------------------------------------------------------------------
    def link_set(self, links, in_use: dict, speed: float, measured=None) -> tuple:
        """(((index, link_length, delay rounded to 0.05 s, sender), ...), V' rounded to 0.1): what a design
        depends on. A link's delay is its configured one, or the measured one where that is longer
        (``measured``: a :class:`~ccc_ros.planning.supervision.LinkDelayMonitor`; the law then runs on older
        data than it is configured for), so a delay that drifts by 0.05 s is a new link set."""
        rows = []
        for k, lk in enumerate(links):
            if lk.source == EMPTY_SOURCE or not in_use.get(lk.source, True):
                continue
            delay = lk.delay if measured is None else max(lk.delay, measured.delay(lk.source))
            rows.append((k, int(lk.link_length), round(round(delay / 0.05) * 0.05, 3), int(lk.source)))
        vp = vprime_at_speed(speed, *self.rp)
        return tuple(rows), round(round(vp / 0.1) * 0.1, 3)   # V' to 0.1: speed drift alone rarely re-blends

    @staticmethod
    def _structure(key: tuple) -> tuple:
        return tuple((k, n, d) for k, n, d, _ in key[0])

    def _problem(self, key: tuple) -> DesignProblem | None:
        rows, vp = key
        if not any(n == 1 for _, n, _, _ in rows) or len({n for _, n, _, _ in rows}) != len(rows):
            return None
        links = tuple(DesignLink(n, d, radar=(n == 1), sender=s) for _, n, d, s in rows)
        by_length = {n: self.configured.get(k, (0.0, 0.0)) for k, n, _, _ in rows}
        reference = tuple(g for n in sorted(by_length) for g in by_length[n]) if self.design_near_configured \
            else None
        return DesignProblem(links, vp, exec_lag=self.exec_lag, prior=self.prior, reference=reference)

    def _design_for(self, key: tuple, t: float) -> Design | None:
        ck = (self._structure(key), key[1])
        if ck in self._cache:
            return self._cache[ck]
        try:
            problem = self._problem(key)
        except DesignError:
            problem = None
        if problem is None:
            return None
        warm = self._design.gains.vector(problem) if self._design is not None and \
            self._design.problem.key() == problem.key() else None
        if self.designer is None:
            d = design_gains(problem, warm_start=warm, **self.design_kwargs)
        else:
            future = self._pending.get(ck)
            if future is None:
                self._pending[ck] = self.designer.submit(design_gains, problem, warm_start=warm,
                                                         **self.design_kwargs)
                return PENDING
            if not future.done():
                return PENDING
            d = self._pending.pop(ck).result()
        self.designs += 1
        self.design_times.append(d.compute_s)
        self._last_design_t = t
        self._cache[ck] = d
        return d

    def _targets(self, key: tuple, links, t: float) -> tuple[dict | None, Design | None]:
        """Gains per link index for the adopted set, and the design behind them (None: fallback; PENDING, and
        no gains: its design is still running)."""
        rows, _ = key
        v2v = [r for r in rows if r[1] > 1]
        out = {k: (0.0, 0.0) for k, lk in enumerate(links) if lk.source != RADAR_SOURCE}
        radar = [k for k, lk in enumerate(links) if lk.source == RADAR_SOURCE]
        if not v2v:
            for k in radar:
                out[k] = self.predecessor_only
            return out, None
        d = self._design_for(key, t)
        if d is PENDING:
            return None, PENDING
        if d is None or not d.certified:
            for k, *_ in rows:
                out[k] = self.configured[k]
            return out, None
        for k, n, _, _ in rows:
            out[k] = d.gains.gains[n]
        return out, d

    # ---- the step -------------------------------------------------------------------------------
    def update(self, t: float, links, in_use: dict, speed: float, measured=None) -> dict[int, tuple[float, float]]:
        """Gains per link index at ``t`` (``measured``: the links' measured delays, see :meth:`link_set`)."""
        key = self.link_set(links, in_use, speed, measured)
        if self._candidate is None or self._structure(key) != self._structure(self._candidate):
            self._candidate, self._candidate_since = key, t
        elif key[1] != self._candidate[1]:
            self._candidate = key        # same links, V' drifted: no new settling time
        adopt = False
        if self._adopted is None:
            adopt = True
        elif self._structure(self._candidate) != self._structure(self._adopted):
            adopt = t - self._candidate_since >= self.settle_s - 1e-9
        elif abs(self._candidate[1] - self._adopted[1]) > VPRIME_HYSTERESIS:
            adopt = t - self._last_design_t >= self.redesign_s - 1e-9
        if adopt:
            target, design = self._targets(self._candidate, links, t)
            if design is PENDING:
                self._in_use = True
                return self.current(t, links)
            if target != self._to:
                self._from = self.current(t, links)
                self._to = target
                # the first step's gains apply at once; later ones (also a first design that ran in the
                # background while the configured gains were in use) blend
                self._blend_t0 = t if self._in_use else -math.inf
                self.switches += self._adopted is not None
                self.events.append({"time": t, "links": [list(r) for r in self._candidate[0]],
                                    "vprime": self._candidate[1], "designed": design is not None})
            if design is not self._design:
                self._adopted_at = t
            self._design = design
            self._adopted = self._candidate
        self._in_use = True
        return self.current(t, links)

    def _blend_weight(self, t: float) -> float:
        """How far the blend from the old gains to the new is at ``t``: 0 at its start, 1 once done (blend_s is
        at least 1 s)."""
        return min(max((t - self._blend_t0) / self.blend_s, 0.0), 1.0)

    def _blended(self, k: int, w: float) -> tuple[float, float]:
        """Link ``k``'s (alpha, beta) at blend weight ``w``."""
        g1 = self._to.get(k, self.configured.get(k, (0.0, 0.0)))
        g0 = self._from.get(k, g1)
        return g0[0] + w * (g1[0] - g0[0]), g0[1] + w * (g1[1] - g0[1])

    def current(self, t: float, links) -> dict[int, tuple[float, float]]:
        """The blended gains at ``t``."""
        w = self._blend_weight(t)
        return {k: self._blended(k, w) for k in range(len(links))}

    # ---- the certificate ------------------------------------------------------------------------
    def _gains_in_use(self, t: float) -> Design | None:
        """The certificate (:func:`~ccc_ros.planning.design.certify`) of the gains in use at ``t`` while they
        blend towards the adopted design; None outside a blend (the gains in use are the design's).

        A blend moves every gain linearly from the old set to the design's; the gains on the way are neither
        set, and neither set's certificate covers them (from predecessor-only gains to a design the blended
        gains amplify for most of the blend), so they are certified as they are."""
        d = self._design
        w = self._blend_weight(t)
        if d is None or w >= 1.0:
            return None
        index = {n: k for k, n, _, _ in self._adopted[0]}
        x = [g for lk in d.problem.ordered for g in self._blended(index[lk.link_length], w)]
        if x == list(d.gains.vector(d.problem)):
            return None
        key = (id(d), tuple(x))
        if key not in self._blend_certs:
            if len(self._blend_certs) > 256:
                self._blend_certs.clear()
            kw = self.design_kwargs
            self._blend_certs[key] = certify(d.problem, x, kw.get("certify_points", 400), kw.get("mixed", 8),
                                             seed=kw.get("seed", 0))
        return self._blend_certs[key]

    def certificate(self, t: float) -> Certificate:
        """The certificate of the gains in use at ``t`` (during a blend: of the blended gains)."""
        d = self._design
        senders = [s for _, n, _, s in (self._adopted[0] if self._adopted else ()) if n > 1]
        errs = [self.model_errors.get(s, math.nan) for s in senders]
        err = max(errs) if errs and all(math.isfinite(e) for e in errs) else math.nan
        blend = self._gains_in_use(t)
        if blend is not None and not blend.certified:
            return Certificate(t, "uncertified", blend.plant_stable, blend.string_stable, blend.peak_gain,
                               blend.peak_omega, blend.delay_margin_s, -blend.string_field,
                               "human prior (the gains on the way to the design)", err, t - self._adopted_at,
                               gains={str(n): list(g) for n, g in blend.gains.gains.items()},
                               links=[[lk.link_length, lk.delay, lk.sender] for lk in d.problem.ordered],
                               reasons=[f"blending to the design: the gains in use are not certified over the "
                                        f"prior (peak |G| {blend.peak_gain:.3f})", *blend.reasons])
        if blend is not None:
            d = blend
        if d is None:
            return Certificate(t, "uncertified", False, False, math.nan, math.nan, math.nan, math.nan,
                               "none (configured or predecessor-only gains)", err, t - self._adopted_at,
                               reasons=["no certified design for the link set"] if senders else
                               ["the first design is running: configured gains"] if self._pending and self._adopted is None else
                               ["no V2V link: predecessor-only gains"])
        checks = self.model_checks()
        validated = bool(checks) and all(c.validated for c, _ in checks)
        prior = (f"human prior alpha {list(self.prior.alpha)} beta {list(self.prior.beta)} "
                 f"tau {list(self.prior.tau)} s")
        peak, peak_w, string = d.peak_gain, d.peak_omega, d.string_stable
        reasons = [r for c, _ in checks for r in c.reasons]
        if validated:
            model = f"{prior}, validated by the identifier's fits of senders {[c.sender for c, _ in checks]}"
            if d.problem.n_max == 2:
                fp, fw = fitted_peak(d.problem, d.gains.vector(d.problem), checks[0][1])
                model += f"; fitted chain of sender {checks[0][0].sender}: peak |G| {fp:.3f}"
                if fp > peak:
                    peak, peak_w = fp, fw
                if fp >= 1.0:
                    string = False
                    reasons.append(f"|G| {fp:.3f} >= 1 at {fw:.3f} rad/s with the fitted model")
        else:
            model = f"{prior} (not validated on the data)"
        state = "certified" if validated and string else "unverified"
        if not validated:
            reasons.append(f"model not validated on the data (identifier prediction RMS {err:.3g} m/s, limit "
                           f"{self.model_error_limit:.3g} m/s)")
        return Certificate(t, state, d.plant_stable, string, peak, peak_w, d.delay_margin_s, -d.string_field,
                           model, err, t - self._adopted_at,
                           gains={str(n): list(g) for n, g in d.gains.gains.items()},
                           links=[[lk.link_length, lk.delay, lk.sender] for lk in d.problem.ordered],
                           reasons=reasons)


def certificate_summary(samples: list[Certificate], period: float) -> dict:
    """summary.json's ``certificate``: time in each state and the smallest margin while certified/unverified."""
    times = {"certified": 0.0, "unverified": 0.0, "uncertified": 0.0}
    margins = []
    for c in samples:
        times[c.state] += period
        if c.state != "uncertified" and math.isfinite(c.margin):
            margins.append(c.margin)
    return {"time_certified_s": times["certified"], "time_unverified_s": times["unverified"],
            "time_uncertified_s": times["uncertified"], "min_margin": float(min(margins)) if margins else None}


__all__ = ["Certificate", "GainSchedule", "certificate_summary"]


def gains_mode(planning: dict | None, override: str | None = None) -> str:
    """How the truck's gains are set: ``override`` (``ccc run --gains``) or the scenario's planning.gains."""
    mode = override or (planning or {}).get("gains", "configured")
    if mode not in ("configured", "designed"):
        raise ValueError(f"planning.gains: {mode!r} must be 'configured' or 'designed'")
    return mode


def schedule_from_parameters(prm: dict, predecessor_only: dict | None = None, **kwargs) -> GainSchedule:
    """The gain schedule of the planning node's link parameters (``planner_parameters``' output):
    configured gains per link index, predecessor-only gains from ``predecessor_only`` ({alpha, beta}; default
    the radar link's configured gains)."""
    configured = {k: (float(a), float(b)) for k, (a, b) in enumerate(zip(prm["link_alpha"], prm["link_beta"]))}
    radar = [k for k, s in enumerate(prm["link_source"]) if int(s) == RADAR_SOURCE]
    if not radar:
        raise ValueError("link_source: designed gains need the radar link (source -1)")
    po = (float(predecessor_only["alpha"]), float(predecessor_only["beta"])) if predecessor_only \
        else configured[radar[0]]
    return GainSchedule(configured, po, (prm["v_max_mps"], prm["h_st_m"], prm["h_go_m"]), **kwargs)
