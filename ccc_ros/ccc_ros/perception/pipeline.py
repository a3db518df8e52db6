"""Activation sequence of the perception level (dissertation Fig. 5.2), one track per broadcaster.

Per sender j, at every 0.1 s tick:
1. the causality detector (5.1)-(5.13) runs from the first message on (vehicle i = the vehicle right ahead,
   seen by radar; the detector compares v_i with v_j);
2. when its indicator R (5.12) turns on at t1, the link-length estimator (5.26) starts on the buffered data
   of [t1 − Δ·δt, t1] and then runs on each new sample;
3. when n̂ has kept one value for Δ·δt (measured on the estimator's own timeline, which starts at
   t1 − Δ·δt — this is how the dissertation gets t2 − t1 = 4.5 s), the network-dynamics identifier
   (5.27)-(5.35) fits an ARX model of order 2 n̂ on the window [t2 − Δ·δt, t2] and is frozen; from then on
   it predicts v_i from v_j and the track reports the prediction error;
4. restart: when R falls to 0, or the discrepancy S (5.13) stays above ``discrepancy_threshold`` for
   ``discrepancy_hold_s`` (a cut-in / cut-out: the current lag disagrees with the history), the estimator and
   the identifier are dropped (and, on a discrepancy event, the detector history returns to (5.10)); if n̂
   changes after convergence, the identifier is dropped and convergence is awaited again.

Two methods (``PipelineConfig.method``): ``"paper"`` runs the dissertation's detector (5.1)-(5.13) and
estimator (5.26) as above; ``"posterior"`` (the product's default, issue 8) runs the same sequence with the
surrogate significance test of :mod:`.significance` as the detector and the integer posterior of
:mod:`.link_posterior` as the estimator (one spacing model shared by the observer's radar and every causal
sender). The identifier and the restart rules are the same for both. The "posterior" method also relays
causality along the broadcasters (:class:`.significance.RelayedCausality`): each tick every sender's own test
runs first, then the tests between neighbouring broadcasters, then the sequence above on the decisions, so
that a far broadcaster is causal when the one behind it is and the two are linked.

Link-length convention: ``link_length`` = n_i,j = i − j (5.14) with i the vehicle right ahead — the number of
vehicles from j (exclusive) to the vehicle ahead (inclusive); the planning law's (2.15) needs the truck's
own link length n + 1.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from .causality import CausalityConfig, CausalityDetector
from .identifier import IdentifierConfig, IdentifierError, ModelPredictor, NetworkIdentifier, fit_in_process
from .link_length import EmpiricalRangePolicy, LinkLengthConfig, LinkLengthEstimator, SpacingCalibrator
from .link_posterior import LinkPosteriorConfig, LinkPosteriorEstimator, PlatoonSpacing
from .significance import RelayedCausality, SignificanceConfig, SignificanceDetector, hold_previous
from . import METHODS


@dataclass(frozen=True)
class PipelineConfig:
    """Settings of the whole perception level.

    Args:
        causality, link, identifier: the three algorithms' settings.
        h_av: the empirical average range policy (§5.4 Monte Carlo table).
        calibrate_h_av: scale H_av online from the radar gap and speed of the vehicle ahead
            (:class:`SpacingCalibrator`), instead of the fixed table.
        distance_reference: what the second number of each sender tuple measures from:
            "observer" — s_j − s_own (front bumper of j to the observer's front bumper; the pipeline
            subtracts the radar gap and ``ahead_length_m``), or "ahead" — s_j − s_i already.
        ahead_length_m: length assumed for the vehicle right ahead when converting (l_av by default).
        converge_hold_s: how long n̂ must keep its value to count as converged (None: Δ·δt).
        discrepancy_threshold: S (5.13) above this counts as a disagreeing lag.
        discrepancy_hold_s: how long S must stay above the threshold to restart the track.
        sender_timeout_s: a sender silent for longer is forgotten.
        method: "posterior" (significance test + integer posterior, the default) or "paper" ((5.1)-(5.26)).
        identify: fit the identifier (5.27)-(5.35) at convergence (off for relevance/link-length studies).
        identify_max_link_length: only links with n̂ up to this are fitted (None: every link). A fit of order
            2 n̂ costs 1-4 s of CPU (n̂ = 1 … 8); with every car of a platoon causal (relayed causality) ten
            links converge within seconds, and the graph's perception node fell 45 s of sim time behind on
            OpenACC part4 (RTF 2.3) until its BSM queue overflowed. 4 covers the planner's V2V slots (the
            truck's own link lengths 2-5 are n̂ + 1).
        significance, posterior: the settings of the "posterior" method's detector and estimator.
        relay_neighbours: "posterior" method only: each broadcaster is also tested against this many nearest
            broadcasters behind it, and is causal when one of them is (:class:`RelayedCausality`); 0 = off (a
            broadcaster's own test alone, as the paper's method always is).
    """

    causality: CausalityConfig = field(default_factory=CausalityConfig)
    link: LinkLengthConfig = field(default_factory=LinkLengthConfig)
    identifier: IdentifierConfig = field(default_factory=IdentifierConfig)
    h_av: EmpiricalRangePolicy = field(default_factory=EmpiricalRangePolicy)
    calibrate_h_av: bool = False
    distance_reference: str = "observer"
    ahead_length_m: float = 4.5
    converge_hold_s: float | None = None
    discrepancy_threshold: float = 0.5
    discrepancy_hold_s: float = 2.0
    sender_timeout_s: float = 5.0
    method: str = "posterior"
    identify: bool = True
    identify_max_link_length: int | None = 4
    significance: SignificanceConfig = field(default_factory=SignificanceConfig)
    posterior: LinkPosteriorConfig = field(default_factory=LinkPosteriorConfig)
    relay_neighbours: int = 2

    def __post_init__(self) -> None:
        m = self.identify_max_link_length
        if m is not None and not (isinstance(m, int) and not isinstance(m, bool) and m >= 1):
            raise ValueError(f"identify_max_link_length: {m!r} must be an integer >= 1 or None")
        if not (isinstance(self.relay_neighbours, int) and self.relay_neighbours >= 0):
            raise ValueError(f"relay_neighbours: {self.relay_neighbours!r} must be an integer >= 0")
        if self.method not in METHODS:
            raise ValueError(f"method: {self.method!r} must be one of {', '.join(METHODS)}")
        if self.distance_reference not in ("observer", "ahead"):
            raise ValueError(f"distance_reference: {self.distance_reference!r} must be 'observer' or 'ahead'")

    @property
    def hold_s(self) -> float:
        """Convergence hold time [s]."""
        c = self.causality
        return c.window * c.dt_s if self.converge_hold_s is None else self.converge_hold_s


@dataclass(frozen=True)
class SenderReport:
    """What perception (5.7)-(5.35), Fig. 5.2, says about one broadcaster at one tick (times [s] on the caller's clock).

    link_length is 0 while unknown (the estimator is inactive); model_a/model_b are empty until the
    identifier has frozen a model.
    """

    sender: object
    causal: bool                 # R (5.12)
    lag_phase: float             # argmax of P (5.7) [s]; NaN before the detector is ready
    concentration: float         # C (5.11)
    discrepancy: float           # S (5.13)
    link_length: int             # n̂ (5.26), 0 = unknown
    converged: bool              # n̂ held for the hold time (Fig. 5.2)
    model_a: tuple = ()          # a_1..a_N of (5.27)
    model_b: tuple = ()          # b_1..b_N of (5.27)
    prediction_mps: float = float("nan")       # v̂_i now from the frozen model
    prediction_rms_mps: float = float("nan")   # RMS of v_i − v̂_i since the model was frozen
    first_causal_s: float | None = None
    converged_s: float | None = None
    kappa: float = 1.0           # H_av scale in use (1 without calibration)
    restarts: int = 0
    link_probability: float = float("nan")   # posterior mass of link_length ("posterior" method)
    p_value: float = float("nan")            # p of the last significance test ("posterior" method)
    relay: object = None                     # causal through this broadcaster (RelayedCausality), None = direct


class _Track:
    """State of one sender in the Fig. 5.2 sequence (detector, buffers, estimator, identifier)."""

    def __init__(self, sender, cfg: PipelineConfig, spacing: PlatoonSpacing | None = None,
                 fit_executor=None, fit_attach_after_s: float | None = None, fit_counts: dict | None = None) -> None:
        self.sender = sender
        self.cfg = cfg
        self.spacing = spacing
        self.fit_executor = fit_executor
        self.fit_attach_after_s = fit_attach_after_s
        self.fit_counts = fit_counts if fit_counts is not None else {"attached": 0, "late": 0}
        self._pending_fit = None
        self._fit_due: float | None = None    # the tick the pending fit's model is attached at (None: when done)
        self._fit_late = False
        if cfg.method == "paper":
            self.detector = CausalityDetector(cfg.causality)
        else:
            self.detector = SignificanceDetector(cfg.significance)
        span = cfg.causality.window + 1
        self.buf_t: deque = deque(maxlen=span)
        self.buf_d: deque = deque(maxlen=span)
        self.buf_vj: deque = deque(maxlen=span)
        self.buf_vi: deque = deque(maxlen=span)
        self.last_seen = -np.inf
        self.first_causal: float | None = None
        self.first_converged: float | None = None
        self.restarts = 0
        self.last_rms = float("nan")      # RMS of the most recent frozen model (kept after it is dropped)
        self._above_since: float | None = None
        self.causal, self.lag_s, self.relay = False, float("nan"), None   # this tick's decision R
        self.estimator: LinkLengthEstimator | LinkPosteriorEstimator | None = None
        self._stop_estimator()

    def _stop_estimator(self) -> None:
        if self.estimator is not None and self.spacing is not None:
            self.spacing.active.discard(self.sender)  # a sender no longer causal leaves the fusion
        self.estimator = None
        self.n_hat: int | None = None
        self.n_since: float | None = None
        self._stop_identifier()

    def _stop_identifier(self) -> None:
        if self._pending_fit is not None:
            self._pending_fit.cancel()        # a fit of a configuration that is gone (running ones finish unused)
            self._pending_fit = None
        self._fit_due, self._fit_late = None, False
        self.converged = False
        self.converged_at: float | None = None
        self.model = None
        self.predictor: ModelPredictor | None = None
        self.prediction = float("nan")
        self._err2 = 0.0
        self._nerr = 0

    def _estimate(self, t: float, d: float, vj: float, vi: float) -> None:
        n = self.estimator.update(d, vj, vi)
        if n is not None and n != self.n_hat:
            self.n_hat, self.n_since = n, t
            if self.converged:
                self._stop_identifier()

    def observe(self, t: float, d: float, vj: float, vi: float) -> None:
        """First half of a tick: buffers, the frozen model's prediction, the direct causality test."""
        cfg = self.cfg
        if self._pending_fit is not None and (self._fit_due is None or t >= self._fit_due - 1e-9):
            if self._pending_fit.done():
                self._attach_fit()           # with the buffers up to the previous tick, as a fit made there
            elif not self._fit_late:         # not done at its tick: attached when done, at a tick that
                self._fit_late = True        # depends on the worker's pace
                self.fit_counts["late"] += 1
        self.buf_t.append(t)
        self.buf_d.append(d)
        self.buf_vj.append(vj)
        self.buf_vi.append(vi)
        # a prediction for this tick from the frozen model (uses v_j up to the previous tick)
        if self.predictor is not None:
            self.prediction = self.predictor.step(vj)
            if np.isfinite(vi):
                self._err2 += (vi - self.prediction) ** 2
                self._nerr += 1
                self.last_rms = float(np.sqrt(self._err2 / self._nerr))
        if cfg.method == "paper":
            self.detector.update(vi, vj)
        else:
            self.detector.update(vi, vj, d)     # (the spacing model took this tick in PerceptionPipeline.update)
        st = self.detector.state
        self.causal, self.lag_s, self.relay = bool(st.indicator), float(st.lag_s), None

    def advance(self, t: float, d: float, vj: float, vi: float, h_av, identifier: NetworkIdentifier,
                relayed: tuple | None = None) -> None:
        """Second half of a tick: the Fig. 5.2 sequence on the decision R (the direct one, or ``relayed``
        (causal, lag, relay id) from :class:`RelayedCausality`)."""
        cfg = self.cfg
        st = self.detector.state
        if relayed is not None:
            self.causal, self.lag_s, self.relay = relayed
        # configuration change by discrepancy (5.13)
        if st.ready and st.discrepancy > cfg.discrepancy_threshold:
            if self._above_since is None:
                self._above_since = t
            if t - self._above_since >= cfg.discrepancy_hold_s - 1e-9:
                self.detector.reset_history()
                self._stop_estimator()
                if self.spacing is not None:
                    self.spacing.forget(self.sender)      # a new configuration: its distance statistics too
                self.restarts += 1
                self._above_since = None
                self.causal, self.lag_s, self.relay = False, float("nan"), None
                return
        else:
            self._above_since = None
        if not self.causal:
            if self.estimator is not None:
                self._stop_estimator()
                self.restarts += 1
            return
        if self.first_causal is None:
            self.first_causal = t
        if self.estimator is None:                       # activation at t1: replay [t1 − Δ·δt, t1]
            if cfg.method == "paper":
                self.estimator = LinkLengthEstimator(cfg.link, h_av)
            else:
                self.estimator = LinkPosteriorEstimator(self.spacing, self.sender, observe=False)
                self.spacing.active.add(self.sender)
            for tq, dq, vjq, viq in zip(self.buf_t, self.buf_d, self.buf_vj, self.buf_vi):
                self._estimate(tq, dq, vjq, viq)
        else:
            self._estimate(t, d, vj, vi)
        if (not self.converged and self.n_hat is not None and self.n_hat >= 1
                and t - self.n_since >= cfg.hold_s - 1e-9):
            self.converged = True
            self.converged_at = t
            if self.first_converged is None:
                self.first_converged = t
            if cfg.identify and (cfg.identify_max_link_length is None or self.n_hat <= cfg.identify_max_link_length):
                self._fit(identifier, t)

    def _fit(self, identifier: NetworkIdentifier, t: float) -> None:
        # lost packets: hold the last value for the fit (nothing heard stays NaN: IdentifierError, no model)
        u, y = hold_previous(np.asarray(self.buf_vj, float)), hold_previous(np.asarray(self.buf_vi, float))
        if self.fit_executor is not None:
            self._pending_fit = self.fit_executor.submit(fit_in_process, identifier.config, u, y, 2 * self.n_hat)
            self._fit_due = None if self.fit_attach_after_s is None else t + self.fit_attach_after_s
            self._fit_late = False
            return
        try:
            model = identifier.fit(u, y, 2 * self.n_hat)
        except IdentifierError:
            model = None
        self._freeze(model, y, u)

    def _attach_fit(self) -> None:
        """The model of a finished fit from ``fit_executor`` (None when it could not be fitted, or when the
        worker failed: the track goes on without a model, as after an IdentifierError)."""
        future, self._pending_fit = self._pending_fit, None
        self.fit_counts["attached"] += 1
        try:
            model = future.result()
        except Exception:            # a worker that died (BrokenProcessPool) costs the model, never the tick
            model = None
        self._freeze(model, hold_previous(np.asarray(self.buf_vi, float)),
                     hold_previous(np.asarray(self.buf_vj, float)))

    def _freeze(self, model, y: np.ndarray, u: np.ndarray) -> None:
        """Keep ``model`` (None: none) and run its predictor on from the held buffers ``y`` = v_i, ``u`` = v_j."""
        self.model = model
        if model is not None:
            self.predictor = ModelPredictor(model, y, u)

    def report(self, kappa: float) -> SenderReport:
        st = self.detector.state
        m = self.model
        return SenderReport(
            sender=self.sender, causal=self.causal, lag_phase=self.lag_s,
            concentration=float(st.concentration), discrepancy=float(st.discrepancy),
            link_length=int(self.n_hat or 0) if self.estimator else 0, converged=bool(self.converged),
            model_a=tuple(float(x) for x in m.a) if m is not None else (),
            model_b=tuple(float(x) for x in m.b) if m is not None else (),
            prediction_mps=float(self.prediction),
            prediction_rms_mps=float(np.sqrt(self._err2 / self._nerr)) if self._nerr else float("nan"),
            first_causal_s=None if self.first_causal is None else float(self.first_causal),
            converged_s=None if self.converged_at is None else float(self.converged_at),
            kappa=float(kappa), restarts=self.restarts,
            link_probability=float(getattr(self.estimator, "probability", float("nan"))),
            p_value=float(getattr(st, "p_value", float("nan"))), relay=self.relay)


class PerceptionPipeline:
    """The perception level for one observer: per-sender detector → estimator → identifier (Fig. 5.2).

    Args:
        config: :class:`PipelineConfig`.
        fit_executor: a ``concurrent.futures.Executor`` to run the identifier's fits in (perception_node: a
            worker process, so that a fit of 1-4 s of CPU does not hold its 10 Hz ticks back); the model is
            attached at the first tick after the fit is done. None (the default): each fit runs inside the tick
            that asks for it. Only the model and its prediction fields depend on it: causality, the link length
            and convergence never use the model.
        fit_attach_after_s: with ``fit_executor``, attach each model at the first tick this long after the tick
            that asked for the fit (lockstep: the reports then do not depend on the worker's pace), not at the
            first tick after it is done (None). A fit not done by then is attached when it is, and counted in
            ``fit_counts["late"]``.

    Call :meth:`update` every 0.1 s (the detector's δt) with the observer's speed, the radar's gap and the
    speed of the vehicle ahead, and every sender heard this tick. A sender known from earlier ticks but
    missing in this one counts as a lost packet (its detector holds), and is forgotten after
    ``sender_timeout_s``.
    """

    def __init__(self, config: PipelineConfig | None = None, fit_executor=None,
                 fit_attach_after_s: float | None = None) -> None:
        self.config = config or PipelineConfig()
        self.fit_executor = fit_executor
        if fit_attach_after_s is not None and not (math.isfinite(fit_attach_after_s) and fit_attach_after_s >= 0):
            raise ValueError(f"fit_attach_after_s: {fit_attach_after_s!r} must be >= 0 s (or None)")
        self.fit_attach_after_s = fit_attach_after_s
        self.fit_counts = {"attached": 0, "late": 0}   # fits from the executor: models attached, late ones
        self.identifier = NetworkIdentifier(self.config.identifier)
        self.calibrator = SpacingCalibrator(self.config.h_av) if self.config.calibrate_h_av else None
        self.spacing = (PlatoonSpacing(self.config.posterior, self.config.h_av)
                        if self.config.method == "posterior" else None)
        if self.spacing is not None:
            self.spacing.active = set()
        self.relay = (RelayedCausality(self.config.significance, self.config.relay_neighbours)
                      if self.config.method == "posterior" and self.config.relay_neighbours > 0 else None)
        self.tracks: dict[object, _Track] = {}

    @property
    def h_av(self):
        """The H_av(v) in use (the fixed table or the online-calibrated one)."""
        return self.calibrator if self.calibrator is not None else self.config.h_av

    def update(self, t: float, own_speed: float, ahead_speed: float, ahead_gap: float,
               senders: Mapping[object, tuple[float, float]]) -> dict[object, SenderReport]:
        """One 10 Hz tick of the Fig. 5.2 sequence for every sender.

        Args:
            t: time [s].
            own_speed: observer speed [m/s].
            ahead_speed: speed of the vehicle right ahead (own speed + radar range rate) [m/s].
            ahead_gap: radar gap to it [m] (NaN when the radar has no target).
            senders: {id: (along-road distance [m], v_j [m/s])}; the distance is s_j − s_own or s_j − s_i
                per ``config.distance_reference``.

        Returns:
            {id: SenderReport} for every tracked sender.
        """
        cfg = self.config
        kappa = 1.0
        if self.calibrator is not None:
            kappa = self.calibrator.update(ahead_gap, ahead_speed, own_speed)
        if self.spacing is not None:
            self.spacing.observe_own(ahead_gap, cfg.ahead_length_m, ahead_speed, own_speed)
        heard = {}
        for sid, (dist, vj) in senders.items():
            d = float(dist)
            if cfg.distance_reference == "observer":
                d = d - ahead_gap - cfg.ahead_length_m
            heard[sid] = (d, float(vj))
        if self.spacing is not None:           # every sender's sample first (from its first message on, and
            self.spacing.observe_senders(heard, float(ahead_speed))   # the segments between them): one chain
        for sid in heard:
            if sid not in self.tracks:
                self.tracks[sid] = _Track(sid, cfg, self.spacing, self.fit_executor, self.fit_attach_after_s,
                                          self.fit_counts)
            self.tracks[sid].last_seen = t
        samples = dict(heard)
        for sid in list(self.tracks):
            if sid in heard:
                continue
            if t - self.tracks[sid].last_seen > cfg.sender_timeout_s:
                if self.spacing is not None:
                    self.spacing.forget(sid)          # its statistics and its place in the fusion
                if self.relay is not None:
                    self.relay.forget(sid)
                del self.tracks[sid]
            else:
                samples[sid] = (np.nan, np.nan)       # a lost packet: the detectors hold
        for sid, (d, vj) in samples.items():          # 1. every direct test
            self.tracks[sid].observe(t, d, vj, float(ahead_speed))
        relayed = {}
        if self.relay is not None:                    # 2. the tests between broadcasters, and the relays
            self.relay.update(samples)
            relayed = self.relay.resolve({sid: (tr.causal, tr.lag_s) for sid, tr in self.tracks.items()})
        for sid, (d, vj) in samples.items():          # 3. the Fig. 5.2 sequence on the decisions
            self.tracks[sid].advance(t, d, vj, float(ahead_speed), self.h_av, self.identifier, relayed.get(sid))
        if self.spacing is not None:
            kappa = self.spacing.kappa if self.tracks else 1.0
        return {sid: tr.report(kappa) for sid, tr in self.tracks.items()}


def with_settings(config: PipelineConfig, **causality) -> PipelineConfig:
    """A copy of ``config`` with some causality settings replaced (sensitivity studies)."""
    return replace(config, causality=replace(config.causality, **causality))
