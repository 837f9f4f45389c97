"""The live separation monitor: telemetry in, alerts, actions and statistics out.

:class:`Monitor` turns the fleet's latest telemetry into one :func:`gcs.fly.separation.assess`
call per tick (woken by any vehicle's position update, coalesced so a burst of updates costs one
tick), logs every alert-level change of a pair with time, vehicles and distances, keeps the flown
minimum separations per pair (:class:`gcs.fly.flown.FlownPairs`), and decides actions per
level:

- ``log``: only record it;
- ``hold``: pause the give-way vehicle (lower priority = later in plan order) and resume it when
  the pair is clear again (below critical and not closing) for ``resume_clear_s``. If stopping
  the give-way vehicle would leave it in the other's way (the other's live velocity still
  enters the cylinder around it) while stopping the other would not, the other holds instead;
  if the pair keeps closing while one holds (or is already inside the cylinder), both hold.
  Resolutions never livelock: a pair still critical with both holding inside each other's
  cylinder, or a hold that lasts ``hold_max_s``, or a pair that needs a second hold, gets a
  deterministic escape of the give-way vehicle — first vertical (to V + 1.5 m above the other),
  then, if that does not clear it within ``hold_max_s``, lateral (H + 1.5 m to the side, away
  from the other); a hold never lasts more than ``3 * hold_max_s`` (then it resumes, logged);
- ``rtl`` / ``land``: send the give-way vehicle home / down (not resumed).

The look-ahead of a vehicle that conforms to its plan (within its conformance bound,
:class:`gcs.fly.conformance.ConformanceBound`) follows its own plan from where it really is along
it, carrying its present offset from the plan; a vehicle that does not conform (off its plan,
leaving it, late or early beyond the bound) is extrapolated on its live velocity. A pair with at
least one conforming vehicle is judged on the plain cylinder the plan was verified for — time to
loss of separation only, no proximity buffer (a verified plan may pass closer than H + the
monitor's margins, never inside the cylinder). Pairs where neither vehicle's intent is known
(both off their plans, or one stale) keep the straight-line levels with their proximity margins;
a stale vehicle's pair is at least a warning. So a verified plan flown within its bounds raises no
warning or critical alert, while a vehicle off its plan is judged on what it is doing; being
inside the cylinder is critical for everyone.

The monitor is built with what it needs: the vehicles' links, an :class:`Actions` object that
carries out its decisions (the flight implements it: each action runs as a task there, so a slow
command never delays the next tick) and, optionally, the plan's :class:`Intent` (where each
vehicle's own plan takes it from where it really is), which sees planned turns the straight-line
look-ahead cannot.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from gcs.core.trajectory import GeodeticOrigin, geodetic_to_enu
from gcs.deconflict.geometry import cylinder_window
from gcs.fly.flown import FlownPairs
from gcs.fly.planlevels import judge_on_plans
from gcs.fly.separation import Assessment, Level, Thresholds, assess

log = logging.getLogger(__name__)

ACTIONS = ("log", "hold", "rtl", "land")


class Actions(Protocol):
    """What the monitor can do to vehicle ``v`` (an index into its links)."""

    def hold(self, v: int) -> None:
        """Stop where it is (pause its mission / setpoints)."""

    def resume(self, v: int) -> None:
        """Go on with its plan after a hold."""

    def escape(self, v: int, offset_enu_m: np.ndarray) -> None:
        """While held, move by ``offset_enu_m`` (metres E, N, U) from where it holds; the
        offset ends when it resumes."""

    def rtl(self, v: int) -> None:
        """Return to launch (not resumed)."""

    def land(self, v: int) -> None:
        """Land where it is (not resumed)."""


class Intent(Protocol):
    """The plan's view of the fleet, from where the vehicles really are along their plans."""

    def update(self, pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray) -> None:
        """The vehicles' latest positions (m) and velocities (m/s), ENU, shape (N, 3)."""

    def conforms(self, k: int) -> bool:
        """Vehicle ``k`` is within its conformance bounds (on its plan, on time)."""

    def reason(self, k: int) -> str:
        """Why vehicle ``k`` does not conform ("" when it does)."""

    def ttlos_s(self, i: int, j: int) -> float:
        """Seconds until the pair loses separation flying on along their plans (inf: not
        within the look-ahead, or a vehicle too far off its plan to tell)."""

    def resume_ttlos_s(self, v: int, other: int) -> float:
        """Seconds until held vehicle ``v``, resuming its plan now, would lose separation
        with ``other`` (inf: not within the look-ahead)."""

    def paths(self, taus_s: np.ndarray) -> np.ndarray:
        """Every vehicle's :meth:`path` at once, shape (N, T, 3), NaN where None."""

    def path(self, k: int, taus_s: np.ndarray) -> np.ndarray | None:
        """Where vehicle ``k``'s plan takes it ``taus_s`` seconds from now, from where it
        really is along it (ENU, shape (T, 3)); None when its plan cannot tell."""


class LogOnly:
    """:class:`Actions` that do nothing (the monitor only records what it would do)."""

    def hold(self, v: int) -> None: ...
    def resume(self, v: int) -> None: ...
    def escape(self, v: int, offset_enu_m: np.ndarray) -> None: ...
    def rtl(self, v: int) -> None: ...
    def land(self, v: int) -> None: ...


@dataclass
class Monitor:
    """Live monitor over a fleet's links.

    Parameters
    ----------
    links : sequence of VehicleLink
        In plan order (index = priority rank unless ``rank`` is given).
    origin : GeodeticOrigin
        Frame for the ENU maths.
    thresholds : Thresholds
    age_s : callable
        ``age_s(monotonic_stamp)`` -> vehicle-seconds age (the fleet's clock scale).
    clock_s : callable
        ``clock_s()`` -> current time for the log (shared-clock seconds).
    actions : Actions
        Carries out holds, resumes, escapes, RTL and landing.
    intent : Intent, optional
        The plan's view of the fleet. Pairs whose vehicles both conform are judged on their
        plans (see the module docstring); any other pair at advisory/warning whose plans meet
        within ``critical_ttlos_s + intent_lead_s`` (:meth:`Intent.ttlos_s`) is acted on as
        critical.
    policy : dict Level -> str
        What to do at each level, one of :data:`ACTIONS`.
    resume_clear_s : float
        Clear time before a held vehicle resumes, vehicle seconds.
    """

    links: Sequence
    origin: GeodeticOrigin
    thresholds: Thresholds
    age_s: Callable[[float], float]
    clock_s: Callable[[], float]
    actions: Actions = field(default_factory=LogOnly)
    intent: Intent | None = None
    policy: dict = field(default_factory=lambda: {Level.ADVISORY: "log",
                                                  Level.WARNING: "log",
                                                  Level.CRITICAL: "hold"})
    rank: Sequence[int] | None = None
    resume_clear_s: float = 2.0
    intent_lead_s: float = 2.0
    #: A hold that lasts this long (vehicle s) without the pair clearing moves on to an escape.
    hold_max_s: float = 10.0
    #: Fleets up to this size have every conforming pair judged on its plans each tick.
    all_pairs_up_to: int = 30

    def __post_init__(self) -> None:
        self.names = [link.name for link in self.links]
        #: Flown statistics per pair (``flown.pairs``, ``flown.report()``).
        self.flown = FlownPairs(self.names, self.thresholds.separation)
        self.log: list[dict] = []
        self.held: dict[int, set[tuple[int, int]]] = {}  # vehicle -> pairs holding it
        self._held_since: dict[int, float] = {}
        #: (vehicle, pair) -> since when the pair has been clear for that held vehicle
        self._clear_since: dict[tuple[int, tuple[int, int]], float] = {}
        self._sent_away: set[int] = set()
        #: Per pair: escapes done in the current episode (0 none, 1 vertical, 2 lateral), when
        #: the last one started, and how many holds the pair has caused.
        self._escape_stage: dict[tuple[int, int], int] = {}
        self._escape_at: dict[tuple[int, int], float] = {}
        self._holds_of_pair: dict[tuple[int, int], int] = {}
        self._plan_noted: set[tuple[int, int]] = set()
        self.ticks = 0
        self.last: Assessment | None = None
        #: per pair of the last tick: 2 judged on both plans, 1 on one plan, 0 straight lines
        self._judged: np.ndarray | None = None
        self._wake = asyncio.Event()
        self.enabled = True
        for link in self.links:
            link.telemetry.on_position(lambda _state: self._wake.set())

    # ---- inputs ------------------------------------------------------------------------

    def snapshot(self):
        """Latest positions (ENU m), velocities (ENU m/s), ages (s) and the active mask."""
        st = [link.telemetry.state for link in self.links]
        lat = np.array([s.lat_deg for s in st])
        lon = np.array([s.lon_deg for s in st])
        alt = np.array([s.alt_amsl_m for s in st])
        ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt)
        pos = np.full((len(st), 3), np.nan)
        if ok.any():
            pos[ok] = geodetic_to_enu(lat[ok], lon[ok], alt[ok], self.origin)
        ned = np.array([s.vel_ned_m_s for s in st], dtype=float).reshape(-1, 3)
        vel = np.stack([ned[:, 1], ned[:, 0], -ned[:, 2]], axis=1)
        age = np.array([self.age_s(s.last_position) if s.link_alive else math.inf for s in st])
        active = np.array([s.in_air or s.armed for s in st])
        return pos, vel, age, active

    def present(self, pos: np.ndarray, age: np.ndarray) -> np.ndarray:
        """Vehicles standing on the ground with a fresh position: traffic for those in the air
        (:mod:`gcs.deconflict.margins`: the plan keeps its cylinder clear of them too)."""
        return np.isfinite(pos).all(axis=1) & (age <= self.thresholds.stale_after_s)

    # ---- one tick ----------------------------------------------------------------------

    def tick(self) -> Assessment:
        """Assess now, log level changes, update statistics, trigger actions."""
        pos, vel, age, active = self.snapshot()
        self._pos, self._vel = pos, vel
        a = assess(pos, vel, age, self.thresholds, rank=self.rank, active=active,
                   present=self.present(pos, age))
        if self.intent is not None:
            self.intent.update(pos, vel)
            self._follow_plans(a)
        self.last = a
        self.ticks += 1
        now = self.clock_s()
        for k, old in self.flown.update(a, now):
            self._log_level(now, (int(a.i[k]), int(a.j[k])), old, int(a.level[k]), a, k)
        if self.enabled:
            self._act(a, now)
        return a

    def _follow_plans(self, a: Assessment) -> None:
        """Levels of pairs with a conforming vehicle from its plan instead of a straight line
        (:func:`gcs.fly.planlevels.judge_on_plans`); a far pair whose plans meet soon is still
        escalated by :meth:`_act`."""
        assert self.intent is not None
        ok = np.array([self.intent.conforms(v) and not a.stale[v] for v in range(a.n)], bool)
        self._judged = judge_on_plans(a, ok, self._pos, self._vel, self.intent.paths,
                                      self.thresholds, all_pairs_up_to=self.all_pairs_up_to)

    def _log_level(self, now, key, old, new, a: Assessment, k: int) -> None:
        i, j = key

        def fin(x):
            return None if not np.isfinite(x) else round(float(x), 2)

        entry = {
            "t_s": round(now, 2), "kind": "alert", "pair": [self.names[i], self.names[j]],
            "from": Level(old).name.lower(), "level": Level(new).name.lower(),
            "distance_m": fin(a.distance_m[k]), "distance_h_m": fin(a.distance_h_m[k]),
            "distance_v_m": fin(a.distance_v_m[k]), "ttlos_s": fin(a.ttlos_s[k]),
            "d_cpa_m": fin(a.d_cpa_m[k]), "stale": bool(a.stale[i] or a.stale[j]),
        }
        if self.intent is not None:
            # What the level was judged on, and why a vehicle's plan was not trusted.
            judged = int(self._judged[k]) if self._judged is not None else 0
            entry["judged_on"] = ("plans", "plan and straight line", "straight lines")[2 - judged]
            off = {self.names[v]: self.intent.reason(v) for v in key
                   if not a.stale[v] and self.intent.reason(v)}
            if off:
                entry["off_plan"] = off
        self.log.append(entry)
        lg = log.warning if new >= Level.WARNING else log.info
        lg("t=%.1f s %s-%s %s -> %s d=%.1f m ttlos=%s", now, self.names[i], self.names[j],
           entry["from"], entry["level"], a.distance_m[k], entry["ttlos_s"])

    def record_action(self, vehicle: int, action: str, reason: str) -> None:
        self.log.append({"t_s": round(self.clock_s(), 2), "kind": "action",
                         "vehicle": self.names[vehicle], "action": action, "reason": reason})
        log.warning("t=%.1f s %s: %s (%s)", self.clock_s(), self.names[vehicle], action, reason)

    def _act(self, a: Assessment, now: float) -> None:
        crit_pairs = set()
        for al in a.alerts(Level.ADVISORY):
            level = al.level
            if level < Level.CRITICAL and self.intent is not None and not al.stale:
                t_plan = self.intent.ttlos_s(al.i, al.j)
                if t_plan <= self.thresholds.critical_ttlos_s + self.intent_lead_s:
                    level = Level.CRITICAL
                    if (al.i, al.j) not in self._plan_noted:
                        self._plan_noted.add((al.i, al.j))
                        self.log.append({"t_s": round(now, 2), "kind": "intent",
                                         "pair": [self.names[al.i], self.names[al.j]],
                                         "note": f"plans meet in {t_plan:.1f} s from where the "
                                                 "vehicles are: acted on as critical"})
                    al = dataclasses.replace(al, level=level, ttlos_s=min(al.ttlos_s, t_plan))
                else:
                    self._plan_noted.discard((al.i, al.j))
            what = self.policy.get(al.level, "log")
            if what == "log":
                if al.level == Level.CRITICAL:
                    crit_pairs.add((al.i, al.j))
                continue
            lost_now = (al.distance_h_m < self.thresholds.separation.h_m
                        and al.distance_v_m < self.thresholds.separation.v_m)
            if al.level == Level.CRITICAL:
                crit_pairs.add((al.i, al.j))
            gw = al.give_way
            other = al.j if gw == al.i else al.i
            note = ""
            if what == "hold" and gw not in self.held and other not in self.held:
                # Hold the give-way vehicle, unless stopping it there leaves it in the
                # other's way while stopping the other would not: then the other holds.
                if not self._stop_clears(gw, other) and self._stop_clears(other, gw):
                    gw, other = other, gw
                    note = " (give-way would stop in its path)"
            reason = (f"{al.level.name.lower()} with {self.names[other]}: "
                      f"d={al.distance_m:.1f} m ttlos={al.ttlos_s:.1f} s{note}")
            if what == "hold":
                pair = (al.i, al.j)
                self._hold(gw, pair, reason, now)
                # Lost already, or still closing while one holds: hold the other one too.
                if not al.stale and (lost_now or (
                        now - self._held_since.get(gw, now) > 1.0 and np.isfinite(al.ttlos_s)
                        and al.ttlos_s <= self.thresholds.critical_ttlos_s)):
                    why = " (lost)" if lost_now else " (still closing)"
                    self._hold(other, pair, f"{al.level.name.lower()} with {self.names[gw]}: "
                                            f"d={al.distance_m:.1f} m ttlos={al.ttlos_s:.1f} s"
                                            f"{why}", now)
                if not al.stale and gw in self.held:
                    self._maybe_escape(gw, other, pair, lost_now, now)
            elif what in ("rtl", "land") and gw not in self._sent_away:
                self._sent_away.add(gw)
                self.record_action(gw, what, reason)
                (self.actions.rtl if what == "rtl" else self.actions.land)(gw)
        self._release(a, now, crit_pairs)

    def _maybe_escape(self, gw: int, other: int, pair, lost_now: bool, now: float, *,
                      stuck: bool = False) -> None:
        """Escalate a hold that does not resolve: vertical escape, then lateral (see module).

        ``stuck``: both hold and neither may resume its plan without meeting the other."""
        stage = self._escape_stage.get(pair, 0)
        held_s = now - self._held_since.get(gw, now)
        both_inside = (lost_now or stuck) and other in self.held and \
            now - max(self._held_since[gw], self._held_since.get(other, now)) > 1.0
        if stage == 0:
            if not (both_inside or held_s > self.hold_max_s
                    or (self._holds_of_pair.get(pair, 0) >= 2 and held_s > 1.0)):
                return
            up_m = self.thresholds.separation.v_m + 1.5
            dz = float(self.links[other].telemetry.state.alt_amsl_m + up_m
                       - self.links[gw].telemetry.state.alt_amsl_m)
            offset = np.array([0.0, 0.0, max(dz, 0.0)])
            why = ("neither can resume its plan without meeting the other" if both_inside
                   and stuck else "loss of separation while both hold" if both_inside
                   else f"held {held_s:.1f} s" if held_s > self.hold_max_s
                   else "second hold of the pair")
            self._escape(gw, other, pair, 1, offset, f"{why}: vertical, climb to {up_m:.1f} m "
                                                     f"above {self.names[other]}", now)
        elif stage == 1 and now - self._escape_at[pair] > self.hold_max_s:
            d = self._pos[other] - self._pos[gw]
            dh = float(np.hypot(d[0], d[1]))
            # Perpendicular to the line between them, to the right of it (deterministic),
            # far enough that the cylinder is left behind.
            side = np.array([d[1], -d[0], 0.0]) / dh if dh > 1e-3 else np.array([1.0, 0, 0])
            offset = side * (self.thresholds.separation.h_m + 1.5)
            self._escape(gw, other, pair, 2, offset, "vertical escape did not clear: lateral, "
                                                     f"{self.thresholds.separation.h_m + 1.5:.1f}"
                                                     " m to the side", now)

    def _escape(self, gw: int, other: int, pair, stage: int, offset: np.ndarray, reason: str,
                now: float) -> None:
        self._escape_stage[pair] = stage
        self._escape_at[pair] = now
        self.record_action(gw, "escape", f"with {self.names[other]}: {reason}")
        self.actions.escape(gw, offset)

    def _stop_clears(self, stop: int, go: int) -> bool:
        """Whether, with ``stop`` stationary and ``go`` on its live velocity, the pair stays
        out of the protected cylinder over the look-ahead."""
        th = self.thresholds
        dp = self._pos[go] - self._pos[stop]
        t_in, t_out = cylinder_window(dp, self._vel[go], th.separation.h_m, th.separation.v_m,
                                      0.0, th.advisory_ttlos_s)
        return not bool(np.isfinite(dp).all() and t_in < t_out)

    def _hold(self, v: int, pair, reason: str, now: float) -> None:
        if v in self._sent_away:
            return
        first = v not in self.held
        self.held.setdefault(v, set()).add(pair)
        for u in pair:
            self._clear_since.pop((u, pair), None)
        if first:
            self._held_since[v] = now
            if not any(pair in pairs for u, pairs in self.held.items() if u != v):
                # a new episode of this pair (not the second vehicle of the same one)
                self._holds_of_pair[pair] = self._holds_of_pair.get(pair, 0) + 1
            self.record_action(v, "hold", reason)
            self.actions.hold(v)

    def _release(self, a: Assessment, now: float, crit_pairs: set) -> None:
        if not self.held:
            return
        index = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(a.i, a.j, strict=True))}
        for v in list(self.held):
            for pair in list(self.held[v]):
                k = index[pair]
                closing = np.isfinite(a.t_cpa_s[k]) and a.t_cpa_s[k] > 0.05
                stale = a.stale[pair[0]] or a.stale[pair[1]]
                clear = pair not in crit_pairs and not stale and (
                    not closing or a.distance_m[k] > self.thresholds.separation.h_m
                    + self.thresholds.advisory_margin_h_m)
                blocked = clear and self._resume_meets(v, pair)
                held_s = now - self._held_since.get(v, now)
                if (blocked or not clear) and held_s <= 3 * self.hold_max_s:
                    self._clear_since.pop((v, pair), None)
                    if blocked and all(u in self.held for u in pair):
                        gw = pair[1] if a.rank[pair[1]] >= a.rank[pair[0]] else pair[0]
                        other = pair[0] if gw == pair[1] else pair[1]
                        # Neither may go on from where it holds: the give-way one escapes
                        # (else the other one goes first).
                        if self._resume_meets(other, pair) and self._resume_meets(gw, pair):
                            self._maybe_escape(gw, other, pair, False, now, stuck=True)
                    continue
                clear = clear and not blocked
                t_clear = self._clear_since.setdefault((v, pair), now)
                if not clear or now - t_clear >= self.resume_clear_s:
                    self.held[v].discard(pair)
                    self._escape_stage.pop(pair, None)
            if not self.held[v]:
                del self.held[v]
                held_s = now - self._held_since.pop(v, now)
                note = "clear" if held_s <= 3 * self.hold_max_s else "hold limit reached"
                self.record_action(v, "resume", f"{note} after {held_s:.1f} s")
                self.actions.resume(v)

    def _resume_meets(self, v: int, pair) -> bool:
        """Whether ``v`` resuming its plan now would meet the other vehicle of ``pair`` within
        ``critical_ttlos_s + intent_lead_s`` (then it holds on: an escape that resumes straight
        back into the other's path resolves nothing)."""
        if self.intent is None:
            return False
        other = pair[1] if pair[0] == v else pair[0]
        return self.intent.resume_ttlos_s(v, other) <= \
            self.thresholds.critical_ttlos_s + self.intent_lead_s

    async def run(self, *, max_rate_hz: float = 100.0, on_tick=None) -> None:
        """Tick on every position update (coalesced, at most ``max_rate_hz``) until cancelled.

        Also ticks at least every 0.5 s, so a vehicle that falls silent is seen going stale.
        """
        while True:
            try:
                async with asyncio.timeout(0.5):
                    await self._wake.wait()
            except TimeoutError:
                pass
            self._wake.clear()
            a = self.tick()
            if on_tick is not None:
                on_tick(a)
            await asyncio.sleep(1.0 / max_rate_hz)


def parse_actions(spec: str | None) -> dict:
    """``"advisory=log,warning=log,critical=hold"`` -> {Level: action}; defaults fill gaps."""
    out = {Level.ADVISORY: "log", Level.WARNING: "log", Level.CRITICAL: "hold"}
    if not spec:
        return out
    for part in spec.split(","):
        if not part.strip():
            continue
        name, _, act = part.partition("=")
        try:
            lv = Level[name.strip().upper()]
        except KeyError:
            raise ValueError(f"unknown alert level {name!r} (advisory, warning, critical)") \
                from None
        if act.strip() not in ACTIONS or lv == Level.NONE:
            raise ValueError(f"unknown action {act!r} for {name} (one of {', '.join(ACTIONS)})")
        out[lv] = act.strip()
    return out
