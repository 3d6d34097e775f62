"""``FusedEKFBelief``: every robot fuses what its teammates report over the team radio.

Each robot keeps the filters of :class:`~estimators.ekf.EKFBelief`, fed by its own camera
only (its *local* estimates), and adds the exchange phase:

1. **Receive.** Payloads that the radio (``env.unwrapped.channel``) delivered are decoded
   and validated by the robot's :class:`~estimators.messages.MessageReceiver` (bad bytes,
   other team, replays, superseded or stale messages are rejected and counted). The
   newest report of each teammate is kept: its pose, its ball and the robots it tracks,
   each stamped with the message time.
2. **Assess.** Each new report is evidence about its sender (:mod:`estimators.trust`):
   its own localisation quality, jumps of its pose between messages, one joint test of
   everything in its reports of the trust window that the receiver can check (its pose
   against the receiver's camera, the receiver where it reports seeing it, the robots and
   the ball it reports against the receiver's own tracks and ball) for one common shift
   (:mod:`estimators.shift`: a robot misled about where it stands reports everything
   shifted alike), and (in the fusion step) whether its ball agrees with the team ball
   built without it. Dempster-Shafer (``assessment="ds"``, default) or the windowed
   chi-square baseline (``"chi2"``) turns the evidence into a trust per teammate;
   ``"none"`` trusts everyone. Reports of a flagged teammate (trust < 0.5) are not used;
   the others' covariances are divided by their trust.
3. **Fuse** (the rule of :func:`~estimators.fusion.fuse_ball_sources`, compiled for every
   receiver at once in :func:`~estimators.kernels.team_ball`). Every report is propagated to
   the receiving time: balls with the friction model, process noise and the unseen
   spreading (so delayed messages, up to the receiver's ``max_age``, are used exactly
   as a late measurement of that time would be, propagated; a reported ball whose sighting
   is older than ``keep_report`` is no longer used); poses and tracked robots as
   a random walk at ``walk_sigma``. Reports carry only the sender's own-camera estimates,
   never what it was told, so no information of the receiver ever comes back to it.
   *Fresh* ball estimates (seen within ``fresh_age``) have independent errors (different
   cameras) and are fused by the information sum after a chi-square gate against each
   other; when no source is fresh, the stale ones share the unseen motion of the ball
   since their sightings (correlated errors), so they are combined by covariance
   intersection (after gating against the most precise one). Teammates come from their
   own reports (or the receiver's own track when that is more precise); opponents are the
   receiver's own tracks plus teammates' reported opponents that no own track explains
   (gated assignment), reported ones merged by covariance intersection.
4. **Send** (:class:`~estimators.sending.SendPolicy`). Event-triggered, as the best SPL
   teams do: a robot sends when what its teammates can predict from its last message is
   off (its position by ``pose_threshold``, its ball by ``ball_threshold``), when it first
   sees or loses the ball, or as a heartbeat that spreads the unused budget evenly; never
   more often than ``min_interval``, and only while the team's spending stays on an even
   pace over the match (the budget lasts the whole game).

Beliefs carry the trust of each teammate (``Belief.trust``), drawn by ``render()``.

The numbers of each phase come from compiled kernels (:mod:`estimators.kernels`, bit for
bit the numpy code they replaced): the reported balls' propagation with its contact check
and the "should have seen it" check (``propagate_reports``, ``drop_missed``, in one call
``age_reports``), a report's checks and the common-shift test (``report_evidence``,
``shift_test``), the trust's combination (``combine_evidence``), the team ball
(``team_ball`` in ``team_fusion``), the send rule and who sends (``send_due`` in
``send_order``), the robots a message reports and its encoding (``message_rows``,
:func:`~estimators.messages.encode_arrays`: the bytes of ``encode_message``), the merged
reported robots and the team picture (``merge_changed``, ``stages.fused_rows``), and the
receive side (each payload decoded once, straight into the row of floats ``keep_reports``
reads, :meth:`~estimators.messages.MessageReceiver.accept_row`;
:mod:`estimators.report_kernels`: every report of a step kept and assessed in one call,
``keep_reports``; the trust's and the common-shift windows as arrays). The receivers'
checks stay Python.
"""

from __future__ import annotations

import numpy as np
from scipy.special import chdtrc, chdtri

from robocup_env import RoboCupEnv

from .ball import at_rest
from .belief import BeliefArrays
from .ekf import EKFBelief
from .fusion import chi2_bound, merge_track_sets, random_walk_position
from .kernels import age_reports, ball_evidence, merge_changed, message_rows, team_fusion
from .messages import MessageReceiver, encode_arrays
from .percepts import Percepts
from .report_kernels import (
    ASSESS_CHI2,
    ASSESS_DS,
    ASSESS_NONE,
    EV_COLUMNS,
    ROW_ROBOTS,
    SHIFT_ITEMS_PER_REPORT,
    add_evidence,
    evidence_quantiles,
    keep_reports,
)
from .sending import FusionParams, SendPolicy
from .shift import OUTLIER_GATE, ShiftWindows
from .stages import fused_rows
from .trust import ChiSquareTrust, TrustAssessor, TrustParams, evidence_from_nis

__all__ = ["FusedEKFBelief", "FusionParams", "SendPolicy"]  # the last two live in estimators.sending

#: NIS given to "no own track where the teammate says it stands, though it lies well in
#: view": chi-square p = 0.05 at 2 dof, mild evidence (the camera misses robots at times)
_NO_TRACK_NIS = 6.0
#: most robots one message reports (its count is 4 bits; a report row holds as many)
_MAX_REPORTED = ROW_ROBOTS
#: NIS given to a teammate's fresh ball report that the receiver's camera should have seen
#: for ``max_misses`` frames but did not (chi-square p = 1e-4 at 2 dof)
_MISSED_NIS = 18.4
#: most trust evidence items one report adds to its pair (localisation, jump, seen, tracks,
#: shift), the ball and missed-ball evidence of :meth:`FusedEKFBelief._fuse` aside
_ITEMS_PER_REPORT = 5
_ASSESS = {"none": ASSESS_NONE, "ds": ASSESS_DS, "chi2": ASSESS_CHI2}
#: chi-square tails (E, 2) and quantiles (E,) given to add_evidence where its records read none


def _evidence_records(size: int) -> tuple:
    """keep_reports' evidence record arrays for ``size`` records: pairs, codes, kinds, values."""
    return (np.zeros((size, 2), dtype=np.int64), np.zeros(size, dtype=np.int64), np.zeros(size, dtype=np.int64),
            np.zeros((size, EV_COLUMNS)))


class FusedEKFBelief(EKFBelief):
    """Per-robot EKFs fused over the team radio, with trust (see the module docstring).

    Args:
        env: a ``robocup_env`` parallel env (its ``channel`` carries the messages).
        fusion: :class:`FusionParams`.
        trust: :class:`~estimators.trust.TrustParams` of the assessment (default
            ``TrustParams(window=FusedEKFBelief.TRUST_WINDOW)``, 10 s; a ``TrustParams`` given
            here is used as it is, its own window included).
        assessment: ``"ds"`` (Dempster-Shafer), ``"chi2"`` (windowed chi-square baseline)
            or ``"none"`` (every teammate trusted).
        localizer, ball, tracker, trust_reset_poses, opponent_slots, overlay_agent: see
            :class:`~estimators.ekf.EKFBelief`.
    """

    ASSESSMENTS = ("ds", "chi2", "none")
    uses_radio = True
    #: s between re-evaluations of the trust when no evidence arrives (expiring evidence)
    TRUST_REFRESH = 0.5
    #: s of evidence the default assessment keeps: a teammate sends about every 4 s on the
    #: SPL budget, so the window spans its last two or three messages
    TRUST_WINDOW = 10.0
    #: chi-square tail probability below which a report counts against its sender. The
    #: filters' estimates are about 1.5 x overconfident (median NEES about 2 where a
    #: chi-square with 2 dof has 1.39), so at the usual 0.1 a quarter of fault-free reports
    #: would count against their senders; at 0.01 about 5 %
    EVIDENCE_P = 0.01
    #: m: a reported robot farther than this from every own track of the receiver is not
    #: compared (it may be one the receiver does not see); a 1 m shift stays inside
    SHIFT_RADIUS = 1.5
    #: m added (as a standard deviation) to each common-shift item: the filters' covariances
    #: leave out a robot's size (where on its body the camera puts it) and are overconfident
    SHIFT_ITEM_SIGMA = 0.15
    #: factor on the claimed covariances of the common-shift items: the filters are about
    #: 1.5 x overconfident (see EVIDENCE_P), and fault-free windows failed the test far
    #: more often than their p-values promise without it
    SHIFT_COV_SCALE = 2.0
    #: p-value of the window's common-shift test below which it counts against the sender.
    #: The fault-free tests have heavy tails (a robot taken for another, a track far off):
    #: about 0.6 % of them fall below 1e-6, against about 40 % of a 1 m shifted robot's.
    #: Measured on seeds 0-3 x 600 steps: 1e-5 gave 0.61 % false alarms, 1e-7 0.44 %, 1e-9
    #: 0.26 % (the biased robot found by 67 %, 58 %, 50 % of its teammates)
    SHIFT_EVIDENCE_P = 1e-9
    #: s after a kick-off or a ball put back on a line without common-shift evidence: the
    #: filters are still leaving the referee's placement
    SHIFT_GRACE = 3.0

    def __init__(self, env, fusion: FusionParams | None = None, trust: TrustParams | None = None,
                 assessment: str = "ds", **kwargs) -> None:
        if assessment not in self.ASSESSMENTS:
            raise ValueError(f"invalid FusedEKFBelief: assessment={assessment!r} (must be one of {self.ASSESSMENTS})")
        super().__init__(env, **kwargs)
        self._ctor_kwargs = {"fusion": fusion, "trust": trust, "assessment": assessment, **kwargs}
        base: RoboCupEnv = env.unwrapped
        cfg = self.config
        n = len(self.possible_agents)
        self.fusion_params = fusion or FusionParams()
        self.assessment = assessment
        self.channel = base.channel
        #: (N,) each robot's team as an index into the radio's teams (Channel.budgets_left)
        self._radio_team = np.array([self.channel.teams.index(self.channel.team_of(a)) for a in self.possible_agents],
                                    dtype=np.int64)
        self._inbox_of = [self.channel.agents.index(a) for a in self.possible_agents]  # into receive_all's list
        self.receivers = [MessageReceiver(i, 0 if self.team_signs[i] > 0 else 1) for i in range(n)]
        self.trust_params = trust or TrustParams(window=self.TRUST_WINDOW)
        # the windows' capacity: a teammate sends at most every min_interval, and a message is
        # received up to its max_age late, so a pair gets at most (window + max_age) /
        # min_interval + 1 reports in a window, each with at most _ITEMS_PER_REPORT + 2 items
        # (its ball's evidence, and a missed ball) or SHIFT_ITEMS_PER_REPORT common-shift items; they
        # start at that, at most 256 (a short min_interval would allocate hundreds of MB for a
        # bound rarely reached), and grow (the same results) should a pair ever hold more
        window = self.trust_params.window
        per_window = int((window + self.receivers[0].max_age) / self.fusion_params.min_interval) + 1
        cap = min((_ITEMS_PER_REPORT + 2) * per_window, 256)
        self.assessor = (TrustAssessor(n, self.trust_params, capacity=cap) if assessment == "ds"
                         else ChiSquareTrust(n, window=window, capacity=cap))
        self.shifts = ShiftWindows(window, n_agents=n, capacity=min(SHIFT_ITEMS_PER_REPORT * per_window, 256))
        self.sender = SendPolicy(n, self.fusion_params, cfg.message_budget, cfg.max_cycles * cfg.dt)
        self._mate = (self.team_signs[:, None] == self.team_signs[None, :]) & ~np.eye(n, dtype=bool)
        self._seq = np.zeros(n, dtype=int)
        #: whether the receiver's own tracks of teammates carry the right names (identities
        #: from the sensor); with anonymous detections they are often misnamed
        self._names_reliable = cfg.sensor_mode == "global_eye" or cfg.camera.robot_identity == "full"
        #: (N, max team size - 1) the teammates of each robot in agent order, padded with the
        #: robot itself (a robot holds no report of itself, so its padding slots stay idle)
        width = max(cfg.team_sizes) - 1
        self._mate_cols = np.array([np.concatenate([np.flatnonzero(row), np.full(width - row.sum(), i)])
                                    for i, row in enumerate(self._mate)], dtype=int).reshape(n, width)
        self._trust, self._trust_time, self._evidence_added, self._trust_changes = None, 0.0, False, -1
        fp = self.fusion_params
        #: age_reports' floats, drop_missed's (entry 4, the time, set per step); _roll those of
        #: propagate_reports for the control period _roll_dt (f, Qs, cap, half; set when it changes)
        self._age_floats = np.array([*self._expected_view(), chi2_bound(2, fp.gate_prob), 0.0, fp.evidence_age])
        self._roll_dt, self._roll = None, None
        #: age_reports' ints: max_misses, then whether to check the misses and to propagate (set per step)
        self._age_ints = np.array([self.ball_params.max_misses, 0, 0], dtype=np.int64)
        #: team_fusion's floats (entry 0, the time, set per step) and its sources (x, age, use)
        self._fuse_floats = np.array([0.0, fp.keep_report, fp.fresh_age, chi2_bound(2, fp.gate_prob), fp.report_sigma],
                                     dtype=float)
        self._sources = (np.zeros((n, n, 4)), np.zeros((n, n)), np.zeros((n, n), dtype=bool))
        #: fused_rows' floats (entry 0, the time, set per step)
        self._picture_floats = np.array([0.0, fp.walk_sigma, fp.track_sigma ** 2, float(self._names_reliable), 2.0,
                                         chi2_bound(2, fp.gate_prob)])
        # keep_reports' constants (entries 0 and 2, the time and the put-back time, set per call)
        tp, fp, cam, field = self.trust_params, self.fusion_params, cfg.camera, cfg.field
        roll, *ball_Q = self.balls.roll_constants(cfg.dt)
        _, decel, stop, stop2, spread = roll.tolist()
        self._keep_Q = tuple(ball_Q)
        self._keep_flags = np.array([_ASSESS[assessment], 0, 0], dtype=np.int64)  # entries 1 and 2 set per call
        self._keep_floats = np.array(
            [0.0, cfg.dt, 0.0, tp.localisation_strength, tp.jump_strength, cfg.robot.max_forward, self.EVIDENCE_P,
             tp.seen_strength, tp.tracks_strength, tp.shift_strength, self.SHIFT_EVIDENCE_P, self.shifts.window,
             fp.walk_sigma, fp.evidence_age, 0.35 * cam.fov, 0.7 * cam.robot_range, self.SHIFT_RADIUS,
             self.SHIFT_COV_SCALE, self.SHIFT_ITEM_SIGMA ** 2, OUTLIER_GATE, decel, stop, stop2, spread, field.half_length,
             field.half_width, _NO_TRACK_NIS], dtype=float)
        self._clear_reports()

    # ------------------------------------------------------------------ lifecycle
    def _clear_reports(self) -> None:
        n = len(self.possible_agents)
        self.rep_ok = np.zeros((n, n), dtype=bool)
        self.rep_time = np.zeros((n, n))
        self.rep_pose = np.zeros((n, n, 3))
        self.rep_pose_cov = np.tile(np.eye(3), (n, n, 1, 1))
        self.rep_ball_ok = np.zeros((n, n), dtype=bool)
        self.rep_ball = np.zeros((n, n, 4))
        self.rep_ball_P = np.tile(np.eye(4), (n, n, 1, 1))
        self.rep_ball_seen = np.zeros((n, n))  # time of the sender's sighting
        # the opponents and robots of unknown team in each report (rep_opp_n of them), and each
        # receiver's merged set of those of its usable teammates _opp_mates (merge_stale),
        # valid until a report arrives
        self.rep_opp_n = np.zeros((n, n), dtype=np.int64)
        self.rep_opp_x = np.zeros((n, n, _MAX_REPORTED, 2))
        self.rep_opp_P = np.zeros((n, n, _MAX_REPORTED, 2, 2))
        self._set_n, self._set_t = np.zeros(n, dtype=np.int64), np.zeros(n)
        self._set_x, self._set_P = np.zeros((n, _MAX_REPORTED * n, 2)), np.zeros((n, _MAX_REPORTED * n, 2, 2))
        self._set_age = np.zeros((n, _MAX_REPORTED * n))
        self._opp_mates = np.zeros((n, n), dtype=bool)
        self._opp_valid = np.zeros(n, dtype=bool)
        self._opp_usable, self._opp_valid_all = None, False  # the usable mask of the last merge; _opp_valid.all()
        self._new = np.zeros((n, n), dtype=bool)
        self._new_any = False  # whether _new holds a report (keep_reports sets one for each)
        self._usable_last = self._mate.copy()
        self._miss = np.zeros((n, n), dtype=int)
        # whether each pair held a report before the newest, that report's time and position
        self._prev = (np.zeros((n, n), dtype=bool), np.zeros((n, n)), np.zeros((n, n, 2)))
        #: keep_reports' report arrays, and its evidence records (room for 16 reports, grown when a step brings more)
        self._rep_arrays = (self.rep_ok, self.rep_time, self.rep_pose, self.rep_pose_cov, self.rep_ball_ok, self.rep_ball,
                            self.rep_ball_P, self.rep_ball_seen, self._miss, self.rep_opp_n, self.rep_opp_x,
                            self.rep_opp_P, self._opp_valid, self._new)
        self._ev = _evidence_records(_ITEMS_PER_REPORT * 16)

    def _reset_estimators(self, seed: int | None, options: dict) -> None:
        super()._reset_estimators(seed, options)
        for r in self.receivers:
            r.reset()
        self.assessor.reset()
        self.shifts.reset()
        self._trust, self._trust_time, self._evidence_added, self._trust_changes = None, 0.0, False, -1
        self._seq[:] = 0
        self._discard_before, self._put_back_time = -np.inf, -np.inf
        self.discarded = 0  # messages made before a kick-off, received after it

    def _restart(self, poses: np.ndarray, ball_at_centre: bool) -> None:
        super()._restart(poses, ball_at_centre)
        self._clear_reports()
        self.sender.reset(poses, ball_known=ball_at_centre)
        self._team = None

    def _predict(self, pc: Percepts, info: dict, actions: dict | None) -> bool:
        """As :class:`EKFBelief`, and what a restart means for the radio: messages made
        before a kick-off (still in flight) describe the world before the formation, and
        balls reported before the referee put the ball back are put back too."""
        restarted = super()._predict(pc, info, actions)
        if restarted:
            self._discard_before = pc.time
        elif info.get("ball_out"):
            self._put_back_time = pc.time
            ok = self.rep_ball_ok
            if ok.any():
                self._put_back_reports(ok)
            self.sender.told(self.balls.exists, self.balls.x, self.balls.P)
        return restarted

    def _put_back_reports(self, rows) -> None:
        """The reported balls at index ``rows`` of the (N, N) report arrays (a mask or
        index arrays), put back on the line at rest."""
        self.rep_ball[rows], self.rep_ball_P[rows] = at_rest(*self._put_back(self.rep_ball[rows], self.rep_ball_P[rows]))

    # ------------------------------------------------------------------ exchange
    def _exchange(self, pc: Percepts, infos: dict) -> None:
        now = pc.time
        self._heads = np.ascontiguousarray(pc.head_yaw if pc.mode == "camera" else np.zeros(len(self.possible_agents)),
                                           dtype=float)
        self._age_reports(pc)
        self._receive(now)
        self._team = self._fuse(now, pc)
        self._send(now)
        self.clock.lap("exchange")

    def _age_reports(self, pc: Percepts) -> None:
        """The reports held, one control period on, in one compiled call
        (:func:`~estimators.kernels.age_reports`):

        - "should have seen it" for teammates' balls (camera frames): a receiver whose
          camera should show a teammate's reported ball (well inside its view, nothing
          tracked in front) but saw no ball there for ``max_misses`` frames in a row drops
          that report, and the miss counts against the sender when its report held a
          recent sighting (a ghost, or a robot that is wrong about where it stands);
        - the reported balls propagated (after the first step): friction, process noise,
          unseen spreading, and the contact noise where a robot the receiver knows of
          stands within reach (it may have moved the ball); the fusion ignores those whose
          sighting is older than ``keep_report``. So are the balls of the robots' last
          messages (what their teammates believe of them,
          :class:`~estimators.sending.SendPolicy`)."""
        dt = self.config.dt
        f, ints = self._age_floats, self._age_ints
        if self._roll_dt != dt:
            roll, Q_free, Q_contact, Q_stopped, cap, half = self.balls.roll_constants(dt)
            self._roll = (np.append(roll, self.ball_params.contact_distance), np.stack([Q_free, Q_contact, Q_stopped]),
                          cap, half)
            self._roll_dt = dt
        check = pc.mode == "camera" and self.config.camera_frame_at(pc.time)
        f[4] = pc.time
        ints[1], ints[2] = check, pc.time > 0
        balls, tb, s = self.balls, self.tracks, self.sender
        gone = age_reports(self.rep_ball_ok, self.rep_ball, self.rep_ball_P, self.rep_ball_seen, self.rep_pose, self.rep_ok,
                           self._mate_cols, balls.x, balls.P, balls.updated, balls.exists, self._miss, self.localizer.x,
                           self._heads, tb.mean, tb.alive, s.ball_ok, s.ball, s.ball_P, f, *self._roll, ints)
        if len(gone) and self.assessment != "none":
            for i, j, recent in gone.tolist():
                if recent:
                    self._ball_evidence(i, j, _MISSED_NIS, pc.time)

    def _receive(self, now: float) -> None:
        if self._new_any:
            self._new[:] = False
            self._new_any = False
        inboxes = self.channel.receive_all()
        if not any(inboxes):
            return
        kept = []  # (receiver, sender, message row) in the order they are kept
        for i, box in enumerate(self._inbox_of):
            for d in inboxes[box]:
                got = self.receivers[i].accept_row(d.payload, now)
                if got is None or not self._mate[i, got[0]]:
                    continue
                if got[1] < self._discard_before - 1e-9:
                    self.discarded += 1
                    continue
                kept.append((i, got[0], got[2]))
        if kept:
            self._keep_reports(kept, now)

    def _keep_reports(self, kept: list[tuple[int, int, np.ndarray]], now: float) -> None:
        """Keep each message of ``kept`` ((receiver, sender, its row of
        :func:`~estimators.messages.decode_row`)) as the newest report of its sender at its receiver,
        its ball propagated from the message time to ``now``, and assess it: every report of
        the step in one compiled call (:func:`~estimators.report_kernels.keep_reports`), in
        order.

        The evidence about the sender ``j`` of a new report at receiver ``i``:

        - ``"localisation"``: its own position sigma (when it says the sender is unsure);
        - ``"jump"``: how far its pose moved since its previous message;
        - ``"seen"``: does receiver ``i``'s camera see ``j`` where ``j`` says it is? Only
          asked when that spot lies well inside ``i``'s view (bearing within 0.35 x the
          field of view, 0.5 m to 0.7 x the robot range): then the nearest confirmed, fresh
          own-team track of ``i`` (by position, not by name: anonymous tracks are often
          named wrongly) should explain it; no track at all counts as mild evidence against;
        - ``"tracks"``: does ``j`` see its teammates where they are? Each own-team robot it
          reports is compared with the nearest teammate position ``i`` knows (its own pose
          and the usable teammates' reports, predicted to now); one chi-square value with
          2 dof per reported robot;
        - ``"shift"`` (``assessment="ds"``): one joint test of everything in the report that
          ``i`` can check, pooled with ``j``'s earlier reports of the trust window
          (:class:`~estimators.shift.ShiftWindows`): a robot misled about where it stands
          reports its pose, its ball and the robots it sees all shifted by the same
          transform. The items (reported - the receiver's own estimate of the same object):
          its pose, against the nearest fresh own-team track of ``i``, asked only when that
          spot lies well inside ``i``'s view; an own-team robot it reports nearer ``i`` than
          every other teammate's claimed position (and within ``SHIFT_RADIUS``), against
          ``i``'s own pose (the others' claims are not references: one of them may be the
          faulty robot, and the blame would go astray); each other robot it reports inside
          ``i``'s view, against ``i``'s nearest fresh track of a matching team within
          ``SHIFT_RADIUS``; its ball, seen within ``evidence_age`` and slow, against ``i``'s
          own ball estimate (not the team ball: it may hold a faulty teammate's report).
          The claimed covariances are scaled by ``SHIFT_COV_SCALE`` and each item's gets
          ``SHIFT_ITEM_SIGMA`` on top; the sender's pose covariance is the error common to
          all. The test's p-value is "shift" evidence (counting against the sender below
          ``SHIFT_EVIDENCE_P``); the per-report "seen" and "tracks" evidence of the same
          items stays (the shift test adds the coherence of a constant shift over the
          window, which they miss), so the kinds are not independent: the shift kind is
          made to flag on its own only on a very strong test. Nothing is compared in the
          first ``SHIFT_GRACE`` seconds after a kick-off (nor balls after a put-back). The
          chi-square baseline stays the plain windowed test of the per-report NIS."""
        index: dict[int, int] = {}
        rows, pairs = [], []
        for i, _, row in kept:
            m = index.setdefault(id(row), len(rows))
            if m == len(rows):
                rows.append(row)
            pairs += i, m
        f = self._keep_floats
        f[0], f[2] = now, self._put_back_time
        shift = self.assessment == "ds" and now - max(self._discard_before, 0.0) >= self.SHIFT_GRACE
        flags = self._keep_flags
        flags[1], flags[2] = shift, now - self._put_back_time >= self.SHIFT_GRACE
        tb, balls, loc = self.tracks, self.balls, self.localizer
        room = len(kept)
        ev = self._ev
        if len(ev[1]) < _ITEMS_PER_REPORT * room:
            ev = self._ev = _evidence_records(_ITEMS_PER_REPORT * room)
        args = (np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(rows), self._rep_arrays, self._prev,
                (loc.x, loc.P, self._heads, self._mate, self._usable_last, tb.alive, tb.confirmed, tb.team, tb.age,
                 tb.mean, tb.cov, balls.exists, balls.x, balls.P), self._keep_Q, f, flags, ev)
        status, records, added, needs = keep_reports(*args, self.shifts.arrays(0))
        if status == -2:  # a common-shift pair might lack room: grow the windows (nothing was done)
            status, records, added, needs = keep_reports(*args, self.shifts.arrays(SHIFT_ITEMS_PER_REPORT * room))
            if status == -2:
                raise RuntimeError("FusedEKFBelief: the common-shift windows grew but keep_reports still finds no room")
        self._opp_valid_all, self._new_any = False, True
        self._evidence_added = self._evidence_added or added
        if status >= 0:
            raise ValueError(f"FusedEKFBelief: the report of sender {kept[status][1]} at receiver {kept[status][0]} "
                             f"(message time {kept[status][2][0]}) gave a NIS that is not >= 0")
        if records:
            pairs, codes, kinds, values = ev
            self._add_evidence(pairs[:records], codes[:records], kinds[:records], values[:records], now, needs)

    def _add_evidence(self, pairs: np.ndarray, codes: np.ndarray, kinds: np.ndarray, values: np.ndarray,
                      now: float, needs: int = 2) -> None:
        """The evidence records of :func:`~estimators.report_kernels.keep_reports` into the
        trust's windows, in order, the NIS and common-shift tests turned into masses by
        scipy's chi-square tails (``chdtrc``, ``chdtri``: the floats of ``chi2_sf`` and
        ``chi2_isf``) around two compiled calls
        (:func:`~estimators.report_kernels.evidence_quantiles`, ``add_evidence``); only the
        tails the records ``needs`` (keep_reports' code: 0 none, 1 the NIS records' tails,
        2 the common-shift tests' too; the others are not read)."""
        e = len(pairs)
        tails, c, d = np.ones((e, 2)), np.ones(e), np.ones(e)  # full size even where add_evidence reads none of them
        if needs > 0:
            tails = chdtrc(values[:, 1:4:2], values[:, 0:3:2])  # (E, 2): chdtrc(dof_a, x_a), chdtrc(dof_b, x_b)
        if needs > 1:
            c = chdtri(2.0, evidence_quantiles(kinds, values, tails))
            d = chdtrc(2.0, c)
        if not add_evidence(pairs, codes, kinds, values, tails, c, d, float(now), self.assessor.evidence_arrays(0)):
            add_evidence(pairs, codes, kinds, values, tails, c, d, float(now), self.assessor.evidence_arrays(len(pairs)))

    # ------------------------------------------------------------------ trust evidence
    def _ball_evidence(self, i: int, j: int, nis: float, now: float) -> None:
        """One "ball" NIS (2 dof) about teammate ``j`` at receiver ``i`` into the trust
        windows (the reports' own evidence goes through :meth:`_add_evidence`)."""
        self._evidence_added = True
        if self.assessment == "chi2":
            self.assessor.add(i, j, nis, 2, now)
            return
        self.assessor.add(i, j, "ball", evidence_from_nis(float(nis), 2, self.trust_params.strength("ball"),
                                                          low=self.EVIDENCE_P), now)

    def _usable(self, now: float) -> tuple[np.ndarray, np.ndarray]:
        """(N, N) whether each teammate's reports are used by each receiver, and (N, N)
        the trust (NaN where not a teammate). The trust is re-evaluated when evidence
        arrived and otherwise every ``TRUST_REFRESH`` seconds (as old evidence expires);
        the same arrays are returned while their values stay (read only)."""
        if self.assessment == "none":
            if self._trust is None:
                self._trusted, self._trust = self._mate.copy(), np.where(self._mate, 1.0, np.nan)
            return self._trusted, self._trust
        if self._trust is None or self._evidence_added or now - self._trust_time >= self.TRUST_REFRESH - 1e-9:
            values = self.assessor.trust_matrix(now)
            changes = self.assessor.matrix_changes
            # unchanged values keep the same arrays (so the merged reported opponents need no new merge)
            if self._trust is None or changes != self._trust_changes:
                trust = np.where(self._mate, values, np.nan)  # NaN off the teammates
                self._trust, self._trust_changes = trust, changes
                self._trusted = self._mate & (trust >= self.trust_params.flag_threshold)
            self._trust_time, self._evidence_added = now, False
        return self._trusted, self._trust  # (read only by the fusion and copied into the beliefs)

    # ------------------------------------------------------------------ fusion
    def _fuse(self, now: float, pc: Percepts) -> dict:
        """Every receiver's team ball from its own ball and its usable teammates' reports
        (:func:`~estimators.kernels.team_fusion`), then the ball evidence of the new reports
        (:meth:`_assess_balls`)."""
        usable, trust = self._usable(now)
        # ball sources: (i, i) the receiver's own estimate, (i, j) teammate j's report
        balls, f = self.balls, self._fuse_floats
        f[0] = now
        x, age, ok = self._sources
        in_belief, bx, bP, bage, any_new = team_fusion(balls.exists, balls.age, balls.x, balls.P, self.rep_ball_ok, usable,
                                                       self.rep_ball_seen, self.rep_ball, self.rep_ball_P, trust, self._new,
                                                       f, x, age, ok)
        self._usable_last = usable
        if any_new and self.assessment != "none":
            self._assess_balls(now, x, age, ok)
        return {"ball": (in_belief, bx, bP, bage), "trust": trust, "usable": usable}

    def _assess_balls(self, now, x, age, ok) -> None:
        """Ball evidence about each teammate whose new report holds a recent sighting of a
        slow ball: its NIS against the fresh team ball built without it, with the
        covariances as claimed (not divided by the trust: the evidence would then excuse
        the distrusted). Stale estimates are not compared (an unseen kick makes the
        receiver's side wrong as often as the sender's), nor rolling balls (velocity errors
        dominate). One compiled call (:func:`~estimators.kernels.ball_evidence`)."""
        fp = self.fusion_params
        loo, use = ball_evidence(x, age, ok, self.balls.P, self.rep_ball_P, self._new, self.rep_ball_ok,
                                 float(fp.fresh_age), float(fp.evidence_age))
        for i, j in zip(*np.nonzero(use)):
            self._ball_evidence(int(i), int(j), float(loo[i, j]), now)

    # ------------------------------------------------------------------ send
    def _send(self, now: float) -> None:
        """The messages due now (:meth:`~estimators.sending.SendPolicy.senders`: who sends,
        in which order, within the team's budget and pace), encoded and sent."""
        loc, balls, ch = self.localizer, self.balls, self.channel
        senders = self.sender.senders(now, loc.x, balls.exists, balls.x, balls.P, self._radio_team,
                                      np.array(ch.budgets_left(), dtype=np.int64), ch.budget)
        if not len(senders):
            return
        for i in senders.tolist():
            if ch.send(self.possible_agents[i], encode_arrays(*self._message_fields(i, now))):
                self._seq[i] = (self._seq[i] + 1) % 65536
                self.sender.sent(i, now, loc.x[i], bool(balls.exists[i]), balls.x[i], balls.P[i])

    def _message_fields(self, i: int, now: float) -> tuple:
        """Robot ``i``'s own estimates as the fields of its message
        (:func:`~estimators.messages.encode_arrays`): pose, ball, then the robots it
        tracks (named teammates first, then the others nearest first;
        :func:`~estimators.kernels.message_rows`)."""
        loc, balls, tb = self.localizer, self.balls, self.tracks
        has_ball = bool(balls.exists[i])
        return (i, 0 if self.team_signs[i] > 0 else 1, now, int(self._seq[i]), loc.x[i], loc.P[i],
                balls.x[i] if has_ball else None, balls.P[i] if has_ball else None,
                float(balls.age[i]) if has_ball else 0.0,
                *message_rows(i, tb.alive, tb.confirmed, tb.team, tb.ident, tb.mean, tb.cov, loc.x))

    # ------------------------------------------------------------------ beliefs
    def _picture(self, time: float) -> BeliefArrays:
        """The team picture: own pose; the fused ball; teammates from their own reports (a
        receiver's anonymous tracks of teammates are often misnamed, so a report replaces
        the named track, unless the sensor names robots and the track is more precise) or
        else the named track; opponents from the receiver's own tracks plus the teammates'
        reported opponents (merged by covariance intersection, :meth:`_merge_reported`) that
        no own opponent track of the receiver explains, that are still precise and that do
        not stand where the receiver or a teammate stands; every receiver in one compiled
        call (:func:`~estimators.kernels.fused_picture`)."""
        team = self._team
        if team is None:
            return super()._picture(time)
        usable = team["usable"]
        self._merge_reported(usable)
        loc, tb = self.localizer, self.tracks
        f = self._picture_floats
        f[0] = time
        owner, tm, ident, mean, cov, ages = fused_rows(
            self._mate, self.rep_ok, usable, tb.alive, tb.confirmed, tb.team, tb.ident, tb.mean, tb.cov, tb.age, self.rep_pose,
            self.rep_pose_cov, self.rep_time, self._set_n, self._set_x, self._set_P, self._set_age, self._set_t, loc.x, f)
        bexists, bx, bP, bage = team["ball"]
        return BeliefArrays.from_filters(time, (loc.x, loc.P, loc.age), (bexists, bx, bP, bage, owner, tm, ident, mean, cov, ages),
                                   team["trust"])

    def _merge_reported(self, usable: np.ndarray) -> None:
        """The opponents (and robots of unknown team) reported by each receiver's usable
        teammates, merged into one set per receiver at the newest report's time (the
        ``_set_*`` arrays): each teammate's set is first predicted (random walk) to that
        time, so that gating and covariance intersection compare estimates of one time
        (:func:`~estimators.kernels.merge_stale`); a receiver's merged set is kept until a
        report arrives or its usable teammates change."""
        if usable is self._opp_usable and self._opp_valid_all:  # the trust kept its mask, no report arrived
            return
        self._opp_usable, self._opp_valid_all = usable, True
        walk = self.fusion_params.walk_sigma
        left = merge_changed(self._mate, usable, self._opp_valid, self._opp_mates, self.rep_opp_n, self.rep_opp_x,
                             self.rep_opp_P, self.rep_time, float(walk), 9.21, self._set_n, self._set_x, self._set_P,
                             self._set_age, self._set_t)
        for i in np.flatnonzero(left):  # more robots than the compiled assignment takes: scipy's
            reports = [(self.rep_time[i, j], self.rep_opp_x[i, j, :k], self.rep_opp_P[i, j, :k])
                       for j in np.flatnonzero(self._mate[i] & usable[i]) for k in [self.rep_opp_n[i, j]] if k > 0]
            t_ref = max(t for t, _, _ in reports)
            sets = [(*random_walk_position(p, c, t_ref - t, walk), np.full(len(p), t_ref - t)) for t, p, c in reports]
            m_, c_, a_, _ = merge_track_sets(sets, rule="ci")
            self._set_n[i], self._set_t[i] = len(m_), t_ref
            self._set_x[i, :len(m_)], self._set_P[i, :len(m_)], self._set_age[i, :len(m_)] = m_, c_, a_

    # ------------------------------------------------------------------ statistics
    def comm_stats(self) -> dict[str, int]:
        """Message statistics since the last reset: the radio's counts summed over both
        teams (sent, delivered, lost, late, refused), the receivers' rejections, and the
        budget per team and the most either team used."""
        out = {"sent": 0, "delivered": 0, "lost": 0, "late": 0, "refused": 0}
        for a in self.possible_agents:
            c = self.channel.counts(a)
            for k in out:
                out[k] += int(c.get(k, 0))
        # rejected: by the receivers' checks, plus messages made before a kick-off that arrived after it
        out["rejected"] = sum(v for r in self.receivers for k, v in r.counts.items() if k != "accepted") + self.discarded
        out["budget"] = int(self.config.message_budget)
        out["used"] = max(int(self.channel.team_counts(t)["used"]) for t in ("blue", "red"))
        return out

    # ------------------------------------------------------------------ overlay
    def _draw(self, canvas) -> None:
        super()._draw(canvas)
        if self.overlay_agent not in self.beliefs:
            return
        b = self.beliefs[self.overlay_agent]
        me = b.self_pose.mean[:2]
        for mate, t in b.trust.items():
            e = b.teammates.get(mate)
            if e is None:
                continue
            colour = (int(255 * (1 - t)), int(255 * t), 0)  # green trusted .. red flagged
            canvas.line(me, e.mean[:2], colour, width_m=0.02 + 0.04 * t)
            canvas.ellipse(e.mean[:2], e.cov[:2, :2], colour)
