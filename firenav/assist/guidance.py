"""Guidance planning and output: the cue said from the update's route (`cues.segments` / `cues.compose`, with
the release when the position is too uncertain and the stop when it is lost), the hazards along the route
ahead and of the person's own state (heat dose, air, no exit), the status text, and the `Guidance` message
itself (hazards said once when they appear, again only after `hazard_rearm_s` away).

`GuidanceMixin` is one part of `firenav.assist.assistant.Assistant`; split out of `assistant.py` (issue 28).
"""

from __future__ import annotations

import numpy as np

from firenav.assist.cues import compose, metres, minutes, segments
from firenav.assist.routing import Decision
from firenav.assist.schema import (
    CueKind,
    Guidance,
    Hazard,
    HazardKind,
    Mode,
    Observation,
    PositionFix,
    Step,
)
from firenav.env.kernels import BACK, FORWARD, JUMP
from firenav.planners.searches import Plan


class GuidanceMixin:
    """The cue, the hazards and the message (a part of `Assistant`)."""

    def _cue(self, d: Decision, fix: PositionFix, lost: bool) -> None:
        """Choose the cue of this update from its route decision; fills `d.first` ... `d.released`."""
        cfg = self.config
        holding, alert, plan, reason = d.holding, d.alert, d.plan, d.reason
        goal_cell = self.graph.cell(*self.target) if self.mode == Mode.TARGET and self.target else None
        goal_name = "the target" if self.mode == Mode.TARGET else "the exit"
        then: list[Step] = []
        covers: tuple[tuple, ...] = ()
        if holding:
            first, cue, seg_key = Step(kind=CueKind.STOP), CueKind.STOP, ("hold",)
            spoken = "Stop: route to the target is cut by fire. Hold here."
        elif alert == CueKind.MAYDAY or plan is None:
            first = Step(kind=CueKind.STOP)
            spoken = f"Mayday: {reason}. Stop and call a mayday."
            cue = CueKind.MAYDAY
            seg_key: tuple = ("mayday",)
        else:
            segs = segments(self.graph, plan.states, plan.actions, 3)
            comp = compose(
                self.graph, segs, self.cell_m, goal_cell, goal_name, cfg.anticipate_moves, uncertain=self._uncertain
            )
            first, then, spoken, seg_key, covers = comp.step, comp.then, comp.spoken, comp.key, comp.covers
            cue = first.kind
            if alert == CueKind.TURN_BACK:
                cue = CueKind.TURN_BACK
                spoken = f"Turn back: {reason}. " + spoken
        released = (self._released or self.release_reason is not None) and not (
            alert == CueKind.TURN_BACK and self._exit_reason in ("air", "request")
        )
        if released:
            # too uncertain to direct: a cue from a cell metres off sends the person the wrong way, and so does a
            # hold or a turn back for fire believed from there (the camera's view is placed at that cell); only
            # a turn back for air (position-free) is still said
            first, cue, then, covers, seg_key = Step(kind=CueKind.OWN_WAY), CueKind.OWN_WAY, [], (), ("own way",)
            if self._released:
                spoken = f"Position uncertain to {metres(2.0 * self._spread_m)}: carry on your own way."
                reason = "position uncertain: the person is left to their own way"
            else:
                spoken = f"{self.release_reason}: carry on your own way."
                # the route's own reason ("cut by fire") is not why the person was left: the map shows no way yet
                reason = (
                    f"{self.release_reason[:1].lower()}{self.release_reason[1:]}: the person is left to their own way"
                )
            plan_said = None
        else:
            plan_said = plan
        if lost and not released:
            cue, first = CueKind.STOP, Step(kind=CueKind.STOP)
            spoken, reason = "Stop: position lost.", "position unusable: " + fix.status.value
            then, covers, seg_key = [], (), ("lost",)
            self._announced.clear()  # once the fix is back, the current cue is said again

        d.first, d.cue, d.seg_key, d.then, d.covers, d.spoken = first, cue, seg_key, then, covers, spoken
        d.plan_said, d.released, d.reason = plan_said, released, reason

    def _hazards(self, obs: Observation, d: Decision, hazards: dict[tuple, Hazard]) -> None:
        """Add the hazards along the route ahead and of the person's own state to `hazards`."""
        cfg = self.config
        plan, route_cut, margin, exit_plan = d.plan, d.route_cut, d.margin, d.exit_plan
        self._route_hazards(plan, hazards, route_cut)
        if obs.fire is not None and self._frame_hot_c is not None and self._frame_hot_c >= cfg.hot_gas_c:
            hazards.setdefault(
                (HazardKind.HOT_GAS,),
                Hazard(
                    kind=HazardKind.HOT_GAS,
                    temperature_c=round(self._frame_hot_c),
                    message=f"Hot gas ahead at {self._frame_hot_c:.0f} degrees (thermal camera).",
                ),
            )
        for lvl in cfg.dose_warnings:
            if self.heat_dose >= lvl:
                hazards[(HazardKind.HEAT_DOSE, lvl)] = Hazard(
                    kind=HazardKind.HEAT_DOSE,
                    message=f"Heat dose rising: {100 * self.heat_dose:.0f} percent of incapacitation.",
                )
        if self.air.alarm:
            hazards[(HazardKind.AIR_ALARM,)] = Hazard(kind=HazardKind.AIR_ALARM, message="Low-air alarm.")
        elif margin is not None and margin < cfg.air.warn_margin_s:
            hazards[(HazardKind.AIR_LOW,)] = Hazard(
                kind=HazardKind.AIR_LOW,
                message=f"Air: {minutes(max(margin, 0.0))} of air to spare for the way out.",
            )
        if exit_plan is None:
            hazards[(HazardKind.NO_EXIT,)] = Hazard(kind=HazardKind.NO_EXIT, message="No safe exit known.")

    def _route_hazards(self, plan: Plan | None, hazards: dict[tuple, Hazard], cut: tuple[int, int] | None) -> None:
        cfg = self.config
        if cut is not None:
            f, r, c = self.lifeline._fcr(cut[0])
            hazards[(HazardKind.ROUTE_CUT, cut[0])] = Hazard(
                kind=HazardKind.ROUTE_CUT,
                distance_m=cut[1] * self.cell_m,
                cell=(f, r, c),
                message=f"Route cut by fire {metres(cut[1] * self.cell_m)} ahead: replanned.",
            )
        if plan is None or len(plan) == 0:
            return
        F, H, W = self.building.shape
        pa = plan.actions
        walk = (pa == FORWARD) | (pa == BACK) | (pa == JUMP)
        moves = np.concatenate([[0], np.cumsum(walk)])
        dist_m = moves * self.cell_m
        ahead = dist_m <= cfg.fire_ahead_m
        cells = plan.states[ahead] >> 2
        fl, rest = np.divmod(cells, H * W)
        rr, cc = np.divmod(rest, W)
        near = self.burning[fl, rr, cc].copy()
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            r2 = np.clip(rr + dr, 0, H - 1)
            c2 = np.clip(cc + dc, 0, W - 1)
            near |= self.burning[fl, r2, c2]
        near[0] = False  # the person's own surroundings are not "ahead"
        hit = np.flatnonzero(near)
        if hit.size:
            d = float(dist_m[ahead][hit[0]])
            hazards[(HazardKind.FIRE_AHEAD,)] = Hazard(
                kind=HazardKind.FIRE_AHEAD,
                distance_m=d,
                message=(f"Fire ahead at {metres(d)}." if d >= 1 else "Fire beside the route."),
            )
        hot_mask = dist_m[ahead] <= cfg.hot_ahead_m
        temps = self.temp[fl[hot_mask], rr[hot_mask], cc[hot_mask]]
        if temps.size and float(temps.max()) >= cfg.hot_gas_c:
            hazards[(HazardKind.HOT_GAS,)] = Hazard(
                kind=HazardKind.HOT_GAS,
                temperature_c=round(float(temps.max())),
                message=f"Hot gas ahead at {float(temps.max()):.0f} degrees.",
            )

    def _status_text(self, tte: float | None, margin: float | None) -> str:
        """Air in minutes left, not percent or "0.0 minutes" (issue 25)."""
        parts = []
        if tte is not None:
            parts.append(f"Exit {minutes(tte)} away.")
        if self.air.fraction is not None:
            m = self.air.model
            left_s = self.air.fraction * m.cylinder_l / self.air.rate_l_min * 60.0
            parts.append(f"{minutes(left_s).capitalize()} of air left.")
        if margin is not None:
            parts.append(f"{minutes(max(margin, 0.0)).capitalize()} of air to spare.")
        return " ".join(parts) or "No status yet."

    def _cells(self, plan: Plan | None) -> list[tuple[int, int, int]]:
        if plan is None:
            return []
        cells = plan.states >> 2
        keep = np.concatenate([[True], cells[1:] != cells[:-1]])
        cells = cells[keep]
        _, H, W = self.building.shape
        f, rest = np.divmod(cells, H * W)
        r, c = np.divmod(rest, W)
        return list(zip(f.tolist(), r.tolist(), c.tolist(), strict=True))

    def _emit(
        self,
        obs: Observation,
        fix: PositionFix,
        confidence: str,
        cue: CueKind,
        step: Step,
        plan: Plan | None,
        exit_plan: Plan | None,
        spoken: str,
        reason: str,
        hazards: dict[tuple, Hazard],
        exit_kind: str | None,
        tte: float | None,
        margin: float | None,
        force: bool,
        extra: str = "",
        then: list[Step] | None = None,
    ) -> Guidance:
        now = float(obs.time_s)
        out: list[Hazard] = []
        said: list[str] = []
        for k, hz in hazards.items():
            last = self._hazard_seen.get(k)
            fresh = k not in self._hazard_prev and (last is None or now - last >= self.config.hazard_rearm_s)
            hz.new = fresh
            if fresh:
                said.append(hz.message)
            self._hazard_seen[k] = now
            out.append(hz)
        self._hazard_prev = set(hazards)
        words = ([spoken] if force else []) + said + ([extra] if extra else [])
        dist = None
        if plan is not None:
            a = plan.actions
            dist = float(np.count_nonzero((a == FORWARD) | (a == BACK) | (a == JUMP))) * self.cell_m
        g = Guidance(
            time_s=now,
            cue=cue,
            step=step,
            then=list(then or []),
            new=bool(force),
            spoken=" ".join(words),
            reason=reason,
            mode=self.mode,
            hazards=out,
            route=self._cells(plan),
            exit_route=self._cells(exit_plan),
            exit_route_kind=exit_kind,
            distance_to_goal_m=dist,
            time_to_exit_s=None if tte is None else round(tte, 1),
            air_remaining=self.air.fraction,
            air_margin_s=None if margin is None else round(margin, 1),
            alarm=self.air.alarm,
            heat_dose=round(self.heat_dose, 4),
            position=fix,
            confidence=confidence,
            policy=self.policy_name,
            knowledge=self.knowledge,
        )
        self._last = g
        return g
