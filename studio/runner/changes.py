"""Parameter changes made while a run is going: applied at the next stride, and logged.

The approach MPC, perception and the jump's force shapes act from the next
decision, a new jump NLP as soon as it is built in the background, the speed
as the next stride's command, the lidar noise, drop-outs and beam step in the
simulated scanner, and the obstacles' distance, height and depth by moving and
resizing the MuJoCo boxes, added or removed ones through the scene's pool of
boxes (never under or next to the robot). The start position and the lidar
seed apply from the next run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from planner.jump import JumpPlanner
from planner.params import JumpParams
from sim.autonomy import Autonomy, Mode
from studio.planning import perception_params
from studio.runner.record import RunRecord
from studio.runner.scenario import lidar_params, scenario_from_settings
from studio.settings import LidarSettings, StudioSettings

# A box is not moved mid-run when it (or its new place) is this close ahead of the CoM or
# behind it: the legs reach ~0.5 m forward, and a box teleported into them is no test.
CHANGE_AHEAD_M = 1.0
CHANGE_BEHIND_M = 0.6
# How far past the course's last face at the start a box may be moved mid-run: the
# episode ends ~3 m past that face once the robot runs freely, and the lidar sees
# ~7 m ahead (PerceptionParams.max_distance_m), so a box this far is seen in time.
MOVE_FARTHER_M = 8.0
BUILD_TRIES = 2  # a failed mid-run NLP build is retried once, then reported as given up


class JumpPlanners(Protocol):
    """Where a run gets its jump NLPs: built once per parameter set, in the background."""

    def jump_planner(self, params: JumpParams, block: bool = True) -> JumpPlanner | None:
        """The planner for ``params``; without ``block``, None while it is being built."""

    def build_failure(self, params: JumpParams) -> tuple[int, str] | None:
        """(tries, error text) of the failed builds for ``params``, if any."""


class LiveChanges:
    """The panels' parameters as one run applies them, stride by stride.

    Args:
        settings: The parameters the run started with.
        planners: Where a changed jump NLP is built.
        on_event: Called with the text of each change applied. Must not block.
    """

    def __init__(
        self,
        settings: StudioSettings,
        planners: JumpPlanners,
        on_event: Callable[[str], None],
    ):
        self.settings = settings  # what the run has applied (or is waiting for)
        self._planners = planners
        self._on_event = on_event
        self._waiting: dict[str, Any] = {}  # changes not applied yet
        self._announced: set[str] = set()  # waiting changes already logged

    def begin(self, loop: Autonomy) -> None:
        """At the run's first step: the jump's force shapes and the scanner's beam step."""
        loop.update_params(jump_shapes=self.settings.shapes.force_shapes())
        # The scenario carries noise and drop-outs; the beam step is set here (the
        # scan at t = 0 was taken already, with the scanner's default 0.25°).
        loop.sim.lidar.configure(lidar_params(self.settings.lidar, loop.sim.lidar.params))

    def apply(self, loop: Autonomy, rec: RunRecord, settings: StudioSettings) -> None:
        """At a touchdown: apply what the panels changed since the last stride, and log it.

        The autonomy loop has already decided this stride, so planning parameters act
        from the next stride's decision and a speed command from its touchdown; the
        world (obstacles, lidar noise) changes at once, in the stride that starts here,
        and is first acted on by the next decision. What cannot change mid-run is logged
        as applying from the next run.

        Args:
            loop: The run's autonomy loop, at a front touchdown.
            rec: The run's record (its change log).
            settings: The panels' parameters now.
        """
        if settings == self.settings and not self._waiting:
            return
        old, self.settings = self.settings, settings
        t = loop.sim.time_s
        changed: list[str] = []  # decisions and commands: from the next stride
        world: list[str] = []  # the simulated world: from this touchdown on
        later: list[str] = []
        updates: dict[str, Any] = {}  # for the loop's update_params, all in one call
        if settings.approach != old.approach:
            updates["approach"] = settings.approach.params
            changed.append("approach MPC")
        perception = perception_params(settings)
        if perception != loop.perception:
            updates["perception"] = perception
            changed.append("perception")
        if settings.jump != old.jump:
            self._waiting["jump"] = settings.jump
            self._announced -= {"jump", "jump retry"}  # news about this set, not the last
        if "jump" in self._waiting:
            changed += self._jump_update(rec, t, updates)
        if settings.shapes != old.shapes:
            self._waiting["shapes"] = settings.shapes
        if "shapes" in self._waiting:
            changed += self._shapes_update(loop, rec, t, updates)
        if settings.robot != old.robot:
            changed += speed_update(loop, settings, old, later, updates)
        if updates:
            loop.update_params(**updates)
        if settings.lidar != old.lidar:
            world += _apply_lidar(loop, settings.lidar, old.lidar, later)
        if settings.obstacles != old.obstacles:
            try:
                moved = apply_course(loop, rec, settings)
                if moved:
                    world.append(moved)
            except ValueError as err:
                later.append(f"obstacles ({err})")
        if later:
            rec.changes.append((t, f"{'; '.join(later)}: applies from the next run"))
        self._log(loop, rec, t, world, changed)

    def _jump_update(self, rec: RunRecord, t: float, updates: dict[str, Any]) -> list[str]:
        """The waiting jump NLP once built; its build's news logged once each."""
        wanted = self._waiting["jump"]
        planner = self._planners.jump_planner(wanted, block=False)
        failed = self._planners.build_failure(wanted)
        if planner is not None:
            del self._waiting["jump"]
            updates["jump_planner"] = planner  # built for ``wanted``: its params
            self._announced.discard("jump")
            return ["jump NLP"]
        if failed is not None and failed[0] >= BUILD_TRIES:
            # Given up: say so once, and keep jumping with the NLP the run has.
            del self._waiting["jump"]
            self._announced.discard("jump")
            rec.changes.append(
                (t, f"jump NLP build failed {failed[0]}×: {failed[1]}; the run keeps its NLP")
            )
        elif failed is not None and "jump retry" not in self._announced:
            self._announced.add("jump retry")
            rec.changes.append((t, f"jump NLP build failed ({failed[1]}): retrying"))
        elif "jump" not in self._announced:
            self._announced.add("jump")
            rec.changes.append((t, "jump parameters changed: NLP building, applies when built"))
        return []

    def _shapes_update(
        self, loop: Autonomy, rec: RunRecord, t: float, updates: dict[str, Any]
    ) -> list[str]:
        """The waiting force shapes, unless a plan made with the old ones may still run."""
        entry = loop.log[-1]
        if entry.jump_kind == "precautionary" and entry.jump_success:
            # A precautionary plan made with the old shapes may still be executed at
            # the next stride: keep plan and controller on the same shapes until then.
            if "shapes" not in self._announced:
                self._announced.add("shapes")
                rec.changes.append((t, "force shapes changed: applied after this jump"))
            return []
        updates["jump_shapes"] = self._waiting.pop("shapes").force_shapes()
        self._announced.discard("shapes")
        return ["force shapes"]

    def _log(
        self, loop: Autonomy, rec: RunRecord, t: float, world: list[str], changed: list[str]
    ) -> None:
        """The applied changes in the run's log, the stride's note and the events."""
        index = loop.log[-1].index
        for parts, text in (
            (world, f"in the world from stride {index}"),
            (changed, f"applied from stride {index + 1}"),
        ):
            if parts:
                text = f"{', '.join(parts)} {text}"
                rec.changes.append((t, text))
                loop.log[-1].note = (loop.log[-1].note + "; " if loop.log[-1].note else "") + text
                self._on_event(text)


def _apply_lidar(
    loop: Autonomy, lidar: LidarSettings, before: LidarSettings, later: list[str]
) -> list[str]:
    """The Lidar panel's noise, drop-outs and beam step in the simulated scanner."""
    out = []
    scanner = lidar_params(lidar, loop.sim.lidar.params)
    if scanner != loop.sim.lidar.params:
        loop.sim.lidar.configure(scanner)
        out.append(
            f"lidar noise {lidar.noise_m * 100:.1f} cm, drop-out {lidar.dropout:.0%}, "
            f"{scanner.n_beams} beams"
        )
    if lidar.seed != before.seed:
        later.append("lidar seed")
    return out


def speed_update(
    loop: Autonomy,
    settings: StudioSettings,
    old: StudioSettings,
    later: list[str],
    updates: dict[str, Any],
) -> list[str]:
    """The panel's v0 becomes the loop's nominal speed (commanded now when it owns it)."""
    out = []
    if settings.robot.start_x_m != old.robot.start_x_m:
        later.append("start position")
    if settings.robot.speed_mps == old.robot.speed_mps:
        return out
    speed = float(np.clip(settings.robot.speed_mps, 1.0, 4.0))  # Scenario's range
    updates["params"] = dataclasses.replace(loop.params, nominal_speed_mps=speed)
    if loop.mode in (Mode.RUNNING, Mode.RECOVERING):
        # update_params commands it now: taken up at the next front touchdown.
        out.append(f"speed {speed:.2f} m/s")
    else:  # the approach MPC commands the speed until the landing
        out.append(f"nominal speed {speed:.2f} m/s (after the landing)")
    return out


def apply_course(loop: Autonomy, rec: RunRecord, settings: StudioSettings) -> str:
    """Move and resize the MuJoCo boxes to the panel's obstacles.

    Returns:
        The log text ("" when the boxes are already there).

    Raises:
        ValueError: If the change cannot be made during a run (a box that would
            move, appear or vanish under or next to the robot, one too far past the
            course, or more boxes than the MuJoCo pool holds).
    """
    start = dataclasses.replace(settings.robot, start_x_m=rec.settings.robot.start_x_m)
    scenario, _ = scenario_from_settings(dataclasses.replace(settings, robot=start))
    sim = loop.sim
    new, old = list(scenario.obstacles), list(sim.obstacles)
    if new == old:
        return ""  # e.g. a refused change undone in the panel
    x = sim.state().x_m
    at_start = scenario_from_settings(rec.settings)[0].obstacles
    end = max((ob.far_face_m for ob in at_start), default=0.0) + MOVE_FARTHER_M
    if any(ob.far_face_m > end for ob in new):
        far = sim.obstacle_x0 + end + rec.x_offset_m
        raise ValueError(f"a box beyond {far:.2f} m needs a new run")
    # Boxes moved, added or removed: none of them may be under or next to the robot.
    for ob in [o for o in old if o not in new] + [o for o in new if o not in old]:
        near = sim.obstacle_x0 + ob.distance_m
        if near < x + CHANGE_AHEAD_M and near + ob.depth_m > x - CHANGE_BEHIND_M:
            raise ValueError(
                f"the box at {near + rec.x_offset_m:.2f} m is next to the robot: not changed"
            )
    sim.place_obstacles(new, relative_to_x_m=None)  # ValueError past the pool's size
    track_x0 = sim.obstacle_x0 + rec.x_offset_m  # sim distances → the studio's track x
    return "obstacles " + ", ".join(
        f"{ob.height_m * 100:.0f} cm at {track_x0 + ob.distance_m:.2f} m" for ob in new
    )
