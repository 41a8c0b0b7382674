"""Approach MPC panel: β, μ, μ_min, Q_F, goal box, speed bounds, T* and the horizon search."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import viser

from planner.params import ApproachParams
from planner.tuned import robot_approach
from studio.panels._base import Panel
from studio.settings import APPROACH_SEARCHES, ApproachSettings


class ApproachPanel(Panel[ApproachSettings]):
    """Widgets for :class:`~planner.params.ApproachParams` (Table I) and the search mode."""

    def __init__(
        self,
        gui: viser.GuiApi,
        on_change: Callable[[], None],
        params: ApproachSettings | None = None,
    ):
        params = params if params is not None else ApproachSettings()
        super().__init__(params, on_change)
        with gui.add_folder("Approach MPC"):
            self._add_weights(gui, params.params)
            self._add_goal(gui, params.params)
            self._add_horizon(gui, params)
            self._add_message(gui)
        for widget in (
            self._beta,
            self._mu,
            self._mu_min,
            self._q,
            self._goal_d,
            self._goal_v,
            self._bounds,
            self._period,
            self._kappa,
            self._max_steps,
            self._search,
        ):
            widget.on_update(self._changed)
        for widget in (self._goal_d, self._goal_v, self._bounds):
            widget.on_update(self._goal_edited)

    @property
    def follows_speed(self) -> bool:
        """Whether the goal box and speed range follow the running speed v0."""
        return bool(self._follow.value)

    def set_follow(self, on: bool) -> None:
        """Turn following v0 on or off (without applying anything)."""
        self._follow.value = bool(on)

    @staticmethod
    def robot_box(speed_mps: float) -> ApproachParams:
        """The robot's approach at a running speed (its goal box rows end at 4 m/s)."""
        return robot_approach(min(speed_mps, 4.0))

    @staticmethod
    def is_robot_box(params: ApproachParams, speed_mps: float) -> bool:
        """Whether ``params`` has the robot's goal box and speed range at this speed."""
        robot = ApproachPanel.robot_box(speed_mps)
        return (params.goal_distance_m, params.goal_speed_mps, params.speed_bounds_mps) == (
            robot.goal_distance_m,
            robot.goal_speed_mps,
            robot.speed_bounds_mps,
        )

    def follow_speed(self, speed_mps: float) -> None:
        """Show the robot's goal box and speed range at v0, if following.

        The goal box is where the jump is feasible at that speed
        (:func:`planner.tuned.robot_approach`, the one ``cheetah-jump evaluate`` uses), so
        that a studio run at 3 m/s plans as the sweeps do. The caller replans.
        """
        if not self.follows_speed:
            return
        with self._lock:
            robot = self.robot_box(speed_mps)
            params = dataclasses.replace(
                self._params.params,
                goal_distance_m=robot.goal_distance_m,
                goal_speed_mps=robot.goal_speed_mps,
                speed_bounds_mps=robot.speed_bounds_mps,
            )
            if params != self._params.params:
                self.set_params(ApproachSettings(params, self._params.search))

    def _goal_edited(self, _event: object = None) -> None:
        if not self._muted:  # an edit by hand: the box is the user's from now on
            self._follow.value = False

    def _add_weights(self, gui: viser.GuiApi, p: ApproachParams) -> None:
        """β and the weights: μ, μ_min and Q_F."""
        self._beta = gui.add_slider(
            "max speed change per stride β",
            min=0.02,
            max=0.95,
            step=0.01,
            initial_value=p.beta,
            hint="β (Table I): the largest speed change per stride, |Δv_i| ≤ β v_i (0.3).",
        )
        self._mu = gui.add_number(
            "input weight discount μ",
            initial_value=p.mu,
            min=0.05,
            max=5.0,
            step=0.05,
            hint="μ (Table I): discount base of the input weights r_i = max(μ^(i−(N−1)), μ_min).",
        )
        self._mu_min = gui.add_number(
            "input weight floor μ_min",
            initial_value=p.mu_min,
            min=0.01,
            max=5.0,
            step=0.05,
            hint="μ_min (Table I): floor of the input weights (must be below μ).",
        )
        self._q = gui.add_vector2(
            "final weights (distance, speed)",
            initial_value=(p.q_final[0][0], p.q_final[1][1]),
            min=(0.01, 0.01),
            max=(100.0, 100.0),
            step=0.1,
            hint="Q_F = diag(q_d, q_v) (eq. 6): terminal weight on the final distance and speed.",
        )

    def _add_goal(self, gui: viser.GuiApi, p: ApproachParams) -> None:
        """The goal box at the jump stride and the speed bounds of every stride."""
        self._follow = gui.add_checkbox(
            "goal box follows v0",
            initial_value=True,
            hint="The robot's goal box and speed range at the running speed (as cheetah-jump "
            "evaluate plans); editing them by hand turns this off.",
        )
        self._goal_d = gui.add_vector2(
            "goal distance range [m]",
            initial_value=p.goal_distance_m,
            min=(0.0, 0.0),
            max=(5.0, 5.0),
            step=0.05,
            hint="d_F (Sec. IV-B): goal box on the distance at the jump stride.",
        )
        self._goal_v = gui.add_vector2(
            "goal speed range [m/s]",
            initial_value=p.goal_speed_mps,
            min=(0.0, 0.0),
            max=(6.0, 6.0),
            step=0.05,
            hint="v_F (Sec. IV-B): goal box on the speed at the jump stride.",
        )
        self._bounds = gui.add_vector2(
            "speed range [m/s]",
            initial_value=p.speed_bounds_mps,
            min=(0.05, 0.05),
            max=(8.0, 8.0),
            step=0.05,
            hint="v_min ≤ v_i ≤ v_max (eq. 7) on every stride.",
        )

    def _add_horizon(self, gui: viser.GuiApi, params: ApproachSettings) -> None:
        """The stride model (T*, κ), the longest horizon and the horizon search."""
        p = params.params
        self._period = gui.add_number(
            "stride period [s]",
            initial_value=p.step_period_s,
            min=0.05,
            max=2.0,
            step=0.005,
            hint="T* (eq. 2): stride period of the approach model.",
        )
        self._kappa = gui.add_slider(
            "speed-change travel share",
            min=0.0,
            max=1.0,
            step=0.05,
            initial_value=p.speed_change_travel,
            hint="κ (ours): share of a stride's speed change in its travel, "
            "d ← d − T*(v + κΔv); "
            "eq. 2: ½, the MuJoCo robot: 0 (its speed-change stride covers ~v T*).",
        )
        self._max_steps = gui.add_number(
            "longest horizon [strides]",
            initial_value=p.max_steps,
            min=1,
            max=500,
            step=1,
            hint="N_max: the longest horizon the MPC considers.",
        )
        self._search = gui.add_dropdown(
            "horizon search",
            options=APPROACH_SEARCHES,
            initial_value=params.search,
            hint="N* search. window: N̂ ± 1 (eq. 9); estimate: the window extended until it "
            "brackets the "
            "optimum; exhaustive: every feasible horizon (eq. 8).",
        )

    def _read(self) -> ApproachSettings:
        off = self._params.params.q_final[0][1]  # the GUI edits the diagonal only
        qd, qv = self._q.value
        params = dataclasses.replace(
            self._params.params,
            beta=self._beta.value,
            mu=self._mu.value,
            mu_min=self._mu_min.value,
            q_final=((qd, off), (off, qv)),
            goal_distance_m=tuple(self._goal_d.value),
            goal_speed_mps=tuple(self._goal_v.value),
            speed_bounds_mps=tuple(self._bounds.value),
            step_period_s=self._period.value,
            speed_change_travel=self._kappa.value,
            max_steps=int(self._max_steps.value),
        )
        return ApproachSettings(params, str(self._search.value))

    def _write(self, params: ApproachSettings) -> None:
        p = params.params
        self._beta.value = p.beta
        self._mu.value = p.mu
        self._mu_min.value = p.mu_min
        self._q.value = (p.q_final[0][0], p.q_final[1][1])
        self._goal_d.value = p.goal_distance_m
        self._goal_v.value = p.goal_speed_mps
        self._bounds.value = p.speed_bounds_mps
        self._period.value = p.step_period_s
        self._kappa.value = p.speed_change_travel
        self._max_steps.value = p.max_steps
        self._search.value = params.search
