"""The stride: six closed-form pieces from front touchdown to landing (Sec. V-A, V-B).

Front stance, aerial I, hind stance and the jumping aerial; each stance is split at
mid-stance into its rise and fall pieces (:data:`~planner.model.state.PIECES`).
:func:`build_stride` accepts numbers or CasADi symbols for the state, the
scalings, the flight time and the shapes; the resulting
:class:`StrideTrajectory` answers sample queries per piece in either backend,
and time queries (``state(t)``, ``feet(t)``...) when numeric. The model itself is
described in :mod:`planner.model`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner import bezier
from planner.model.pieces import (
    Piece,
    _backend,
    body_lower_corners,
    body_point,
    integrate_piece,
    shoulder_position,
    touchdown_offset_x,
)
from planner.model.state import (
    FRONT,
    HIND,
    PIECES,
    BodyState,
    ForceShapes,
    StanceScalings,
)
from planner.params import GaitParams, RobotParams, check_finite, check_range


def build_stride(
    state: BodyState | tuple[Any, ...],
    scalings: StanceScalings,
    flight_time_s: Any,
    robot: RobotParams = RobotParams(),
    gait: GaitParams = GaitParams(),
    shapes: ForceShapes | None = None,
) -> StrideTrajectory:
    """Build the analytic trajectory of one stride from front touchdown.

    Works with numbers (returning a numeric trajectory) and with CasADi
    symbols for any of ``state``, ``scalings``, ``flight_time_s`` or the
    shapes (returning expressions for the jump NLP).

    Args:
        state: State at front touchdown, a :class:`BodyState` or a 6-tuple of
            numbers/expressions (x, z, θ, ẋ, ż, θ̇).
        scalings: The four force scalings α (N).
        flight_time_s: Duration T_air2 of the final (jumping) aerial phase.
        robot: Robot parameters.
        gait: Gait timing and default shapes.
        shapes: Per-channel force shapes; the gait's common shape when None.

    Returns:
        The stride's :class:`StrideTrajectory`.

    Raises:
        ValueError: If numeric inputs are not finite or the flight time is negative.
    """
    symbolic_inputs = [flight_time_s, *vars(scalings).values()]
    if isinstance(state, BodyState):
        state = tuple(state.as_array())
    else:
        state = tuple(state)
        if len(state) != 6:
            raise ValueError(f"state must have 6 entries (x, z, θ, ẋ, ż, θ̇), got {len(state)}")
        symbolic_inputs += list(state)
    for name, value in vars(scalings).items():
        if not bezier.is_symbolic(value):
            check_finite(name, value)
    if not bezier.is_symbolic(flight_time_s):
        check_range("flight_time_s", flight_time_s, 0.0, 5.0)
    for value in state:
        if not bezier.is_symbolic(value):
            check_finite("state", value)
    shapes = shapes or ForceShapes.from_gait(gait)

    m, g, alpha = robot.mass_kg, robot.gravity_mps2, robot.inertia_ratio
    half = 0.5 * gait.stance_duration_s
    durations = (half, half, gait.aerial_duration_s, half, half, flight_time_s)
    channel = {
        FRONT: (scalings.alpha_x_front, scalings.alpha_z_front, shapes.front_x, shapes.front_z),
        HIND: (scalings.alpha_x_hind, scalings.alpha_z_hind, shapes.hind_x, shapes.hind_z),
    }
    zero = np.zeros(4)

    pieces: list[Piece] = []
    t_start: Any = 0.0
    foot_x: Any = None
    for k, ((name, leg), duration) in enumerate(zip(PIECES, durations, strict=True)):
        if leg is None:
            ux = uz = zero
            foot_x = None
        else:
            ax, az, shape_x, shape_z = channel[leg]
            half_index = 0 if PIECES[k - 1][1] != leg else 1
            if half_index == 0:  # touchdown: place the foot relative to the shoulder
                xs, _ = shoulder_position(state[0], state[1], state[2], leg, robot)
                foot_x = xs + touchdown_offset_x(state[3], leg, gait)
            ux = ax / m * shape_x[half_index]
            uz = az / m * shape_z[half_index]
        lever_x = 0.0 if foot_x is None else foot_x
        coeffs = integrate_piece(state, ux, uz, duration, lever_x, alpha, g)
        piece = Piece(name, leg, t_start, duration, foot_x, ux, uz, *coeffs)
        pieces.append(piece)
        state = piece.end_state()
        t_start = t_start + duration
    return StrideTrajectory(pieces, robot, gait)


class StrideTrajectory:
    """Analytic trajectory of one stride: six Bézier pieces, queried in closed form.

    Per-piece sample queries (``sample_*``) work for numeric and symbolic
    trajectories; time queries (``state``, ``shoulders``, ``feet``,
    ``forces``, ``body_corners``) need a numeric one.
    """

    def __init__(self, pieces: list[Piece], robot: RobotParams, gait: GaitParams):
        self.pieces = pieces
        self.robot = robot
        self.gait = gait
        self.symbolic = any(
            bezier.is_symbolic(c) for p in pieces for c in (p.x, p.pitch, p.duration_s)
        )
        self._elevated: np.ndarray | None = None  # (piece, state, degree 10) cache for state(t)
        self._swing_tables: dict[str, np.ndarray] = {}  # per leg, for feet(t)

    # ------------------------------------------------------------------ phase times
    @property
    def phase_times(self) -> tuple[Any, Any, Any, Any]:
        """(t1, t2, t3, t4): end of front stance, start/end of hind stance, landing."""
        ends = [p.t_start_s + p.duration_s for p in self.pieces]
        return ends[1], ends[2], ends[4], ends[5]

    @property
    def duration_s(self) -> Any:
        """Total stride duration t4."""
        return self.phase_times[3]

    @property
    def breakpoints(self) -> np.ndarray:
        """Start times of the six pieces plus t4 (numeric trajectories only)."""
        self._require_numeric()
        return np.array([float(p.t_start_s) for p in self.pieces] + [float(self.duration_s)])

    def final_state(self) -> tuple[Any, ...]:
        """State at t4 (landing), as numbers or expressions."""
        return self.pieces[-1].end_state()

    # ------------------------------------------------------------------ per-piece samples
    def sample_state(self, k: int, s: Any) -> tuple[Any, ...]:
        """(x, z, θ, ẋ, ż, θ̇) at normalised times s of piece k."""
        p = self.pieces[k]
        basis: dict[int, np.ndarray] = {}  # one basis matrix per degree, shared by x and z
        out = []
        for c in (p.x, p.z, p.pitch, p.vx, p.vz, p.pitch_rate):
            n = bezier.degree(c)
            if n not in basis:
                basis[n] = bezier.bernstein_basis(n, s)
            out.append(basis[n] @ c)
        return tuple(out)

    def sample_time(self, k: int, s: Any) -> Any:
        """Absolute times of the normalised samples s of piece k."""
        p = self.pieces[k]
        s = np.asarray(s, dtype=float)
        return (
            p.t_start_s + s * p.duration_s
            if self.symbolic
            else p.t_start_s + s * float(p.duration_s)
        )

    def sample_forces(self, k: int, s: Any) -> tuple[Any, Any, Any, Any]:
        """Ground forces (F_x front, F_z front, F_x hind, F_z hind) in N at samples of piece k."""
        p = self.pieces[k]
        fx = bezier.evaluate(p.ux, s) * self.robot.mass_kg
        fz = bezier.evaluate(p.uz, s) * self.robot.mass_kg
        zero = 0.0 * fx
        if p.leg == FRONT:
            return fx, fz, zero, zero
        if p.leg == HIND:
            return zero, zero, fx, fz
        return zero, zero, zero, zero

    def sample_shoulder(self, k: int, s: Any, leg: str) -> tuple[Any, Any]:
        """Shoulder (x, z) of a leg pair at samples of piece k."""
        x, z, th = self.sample_state(k, s)[:3]
        return shoulder_position(x, z, th, leg, self.robot)

    def sample_body_corners(self, k: int, s: Any) -> list[tuple[Any, Any]]:
        """World (x, z) of the torso's lower front and rear corners at samples of piece k."""
        x, z, th = self.sample_state(k, s)[:3]
        return [body_point(x, z, th, c) for c in body_lower_corners(self.robot)]

    def _swing(self, k: int, leg: str) -> tuple[Any, Any, Any, Any, Any]:
        """(lift-off time, touchdown time, lift-off offset x, z, touchdown offset x).

        Offsets are of the foot from the shoulder. The front pair flies from
        t1 to t4. The hind pair touches down at t2 after a flight that began
        before this stride: it is taken to have lifted off one nominal aerial
        phase before front touchdown at the mirror image of its touchdown
        offset (an assumption: the state at front touchdown does not record
        it). Its next flight starts at t3 and is expected to last until after
        the next front stance and aerial I. The touchdown offset uses the CoM
        speed at touchdown (the neutral point), i.e. at t4 or t2.
        """
        t1, t2, t3, t4 = self.phase_times
        vx_land = self.pieces[5].vx[-1]
        if leg == FRONT:
            p = self.pieces[1]
            xs, zs = shoulder_position(p.x[-1], p.z[-1], p.pitch[-1], FRONT, self.robot)
            dx_land = touchdown_offset_x(vx_land, FRONT, self.gait)
            return t1, t4, self.pieces[0].foot_x_m - xs, -zs, dx_land
        if k <= 2:
            dx_land = touchdown_offset_x(self.pieces[2].vx[-1], HIND, self.gait)
            lift = -self.gait.aerial_duration_s
            return lift, t2, -dx_land, self.gait.swing_hind.z_m[-1], dx_land
        p = self.pieces[4]
        xs, zs = shoulder_position(p.x[-1], p.z[-1], p.pitch[-1], HIND, self.robot)
        t_land = t4 + self.gait.stance_duration_s + self.gait.aerial_duration_s
        dx_land = touchdown_offset_x(vx_land, HIND, self.gait)
        return t3, t_land, self.pieces[3].foot_x_m - xs, -zs, dx_land

    def sample_foot(self, k: int, s: Any, leg: str) -> tuple[Any, Any]:
        """Foot (x, z) of a leg pair at samples of piece k.

        On the ground in stance; in flight, the swing curve relative to the
        shoulder (Fig. 6), completed in ``swing_fraction`` of the flight and
        then held.
        """
        p = self.pieces[k]
        s = np.asarray(s, dtype=float)
        if p.leg == leg:
            x = p.foot_x_m * np.ones_like(s)
            return x, 0.0 * x
        curve = self.gait.swing_front if leg == FRONT else self.gait.swing_hind
        t = self.sample_time(k, s)
        t_lift, t_land, dx0, dz0, dx_land = self._swing(k, leg)
        _, _, fmin, fmax = _backend(t, t_land)
        tau = fmax(fmin((t - t_lift) / (self.gait.swing_fraction * (t_land - t_lift)), 1.0), 0.0)
        dx = bezier.evaluate_at((dx0, *curve.x_m[:-1], dx_land), tau)
        dz = bezier.evaluate_at((dz0, *curve.z_m), tau)
        xs, zs = self.sample_shoulder(k, s, leg)
        return xs + dx, zs + dz

    # ------------------------------------------------------------------ time queries
    def _require_numeric(self) -> None:
        if self.symbolic:
            raise TypeError("time queries need a numeric trajectory; use the sample_* methods")

    def _locate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Piece index and normalised time for each t (clipped to [0, t4])."""
        self._require_numeric()
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError(f"t must be a finite scalar or 1-D array, got {t!r}")
        bp = self.breakpoints
        t = np.clip(t, 0.0, bp[-1])
        k = np.clip(np.searchsorted(bp, t, side="right") - 1, 0, len(self.pieces) - 1)
        dur = bp[k + 1] - bp[k]
        s = np.where(dur > 0.0, (t - bp[k]) / np.where(dur > 0.0, dur, 1.0), 0.0)
        return t, k, s

    def _gather(self, t: Any, fn, width: int) -> np.ndarray:
        _, k, s = self._locate(t)
        out = np.empty((s.size, width))
        for piece in np.unique(k):
            mask = k == piece
            out[mask] = np.column_stack(fn(int(piece), s[mask]))
        return out

    def state(self, t: Any) -> np.ndarray:
        """State (x, z, θ, ẋ, ż, θ̇) at times t (s), shape (len(t), 6).

        Every piece's six polynomials are elevated once to the common degree
        10, so a query is one Bernstein basis for all t and one contraction
        (no per-piece Python loop).
        """
        _, k, s = self._locate(t)
        return self._state_at(k, s)

    def _state_at(self, k: np.ndarray, s: np.ndarray) -> np.ndarray:
        """:meth:`state` at pieces k and their normalised times s."""
        if self._elevated is None:
            top = max(bezier.degree(p.pitch) for p in self.pieces)
            self._elevated = np.array(
                [
                    [
                        bezier.elevate(np.asarray(c, dtype=float), top - bezier.degree(c))
                        for c in (p.x, p.z, p.pitch, p.vx, p.vz, p.pitch_rate)
                    ]
                    for p in self.pieces
                ]
            )
        basis = bezier.bernstein_basis(self._elevated.shape[-1] - 1, s)
        return np.einsum("ti,tji->tj", basis, self._elevated[k])

    def forces(self, t: Any) -> np.ndarray:
        """Ground forces (F_x f, F_z f, F_x h, F_z h) in N at times t, shape (len(t), 4)."""
        return self._gather(t, self.sample_forces, 4)

    def shoulders(self, t: Any) -> np.ndarray:
        """Shoulder positions (x_f, z_f, x_h, z_h) at times t, shape (len(t), 4)."""
        pose = self.state(t)[:, :3].T
        front = shoulder_position(*pose, FRONT, self.robot)
        return np.column_stack([*front, *shoulder_position(*pose, HIND, self.robot)])

    def feet(self, t: Any) -> np.ndarray:
        """Foot positions (x_f, z_f, x_h, z_h) at times t, shape (len(t), 4)."""
        return self.state_and_feet(t)[1]

    def state_and_feet(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`state` and :meth:`feet` at times t, the state computed once for both.

        The vectorised form of :meth:`sample_foot` (the same numbers to ~1e-15): one
        state query for all t, and per leg one Bernstein basis of the swing curve at
        every sample's phase τ, contracted with each sample's piece's control points.
        The verification (``planner.jump.box_clearance``) spends most of its time here:
        the per-piece loop took 18 ms of its 20.
        """
        _, k, s = self._locate(t)
        # The absolute time as sample_time() forms it from (piece, s).
        start = np.array([float(p.t_start_s) for p in self.pieces])
        duration = np.array([float(p.duration_s) for p in self.pieces])
        t = start[k] + s * duration[k]
        state = self._state_at(k, s)
        pose = state[:, :3].T
        out = np.empty((s.size, 4))
        for col, leg in ((0, FRONT), (2, HIND)):
            xs, zs = shoulder_position(*pose, leg, self.robot)
            table = self._swing_table(leg)
            row = table[k]
            stance, t_lift, t_land = row[:, 0] > 0.5, row[:, 1], row[:, 2]
            span = self.gait.swing_fraction * (t_land - t_lift)
            tau = np.clip((t - t_lift) / np.where(stance, 1.0, span), 0.0, 1.0)
            curve = self.gait.swing_front if leg == FRONT else self.gait.swing_hind
            nx, nz = len(curve.x_m), len(curve.z_m)  # degrees: one control point added
            px = np.column_stack(
                [row[:, 3], np.broadcast_to(curve.x_m[:-1], (s.size, nx - 1)), row[:, 5]]
            )
            pz = np.column_stack([row[:, 4], np.broadcast_to(curve.z_m, (s.size, nz))])
            dx = np.einsum("ti,ti->t", bezier.bernstein_basis(nx, tau), px)
            dz = np.einsum("ti,ti->t", bezier.bernstein_basis(nz, tau), pz)
            out[:, col] = np.where(stance, row[:, 6], xs + dx)
            out[:, col + 1] = np.where(stance, 0.0, zs + dz)
        return state, out

    def _swing_table(self, leg: str) -> np.ndarray:
        """Per piece: (in stance, lift-off t, touchdown t, dx0, dz0, dx_land, stance foot x).

        The numbers :meth:`sample_foot` takes from :meth:`_swing` and the piece, cached.
        """
        tables = self.__dict__.setdefault("_swing_tables", {})  # also on unpickled strides
        if leg not in tables:
            rows = []
            for k, p in enumerate(self.pieces):
                if p.leg == leg:
                    rows.append([1.0, 0.0, 1.0, 0.0, 0.0, 0.0, float(p.foot_x_m)])
                else:
                    rows.append([0.0, *(float(v) for v in self._swing(k, leg)), 0.0])
            tables[leg] = np.array(rows)
        return tables[leg]

    @staticmethod
    def _both(fn, k: int, s: Any) -> tuple[Any, Any, Any, Any]:
        return (*fn(k, s, FRONT), *fn(k, s, HIND))

    def body_corners(self, t: Any) -> np.ndarray:
        """Lower front and rear torso corners (x_fc, z_fc, x_rc, z_rc) at times t."""
        return self._gather(
            t, lambda k, s: [v for c in self.sample_body_corners(k, s) for v in c], 4
        )

    def phase_at(self, t: float) -> str:
        """Name of the phase at time t."""
        _, k, _ = self._locate(t)
        return self.pieces[int(k[0])].name
