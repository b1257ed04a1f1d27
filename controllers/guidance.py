"""The paper's brake guidance for one control tick (docs/method.md, sections 4 and 5).

Inputs are what the walker knows (pose from localisation, wheel speeds and human wheel torques,
measured or estimated); outputs are brake levels in [0, 1] and a holding-brake flag, plus
diagnostics.

    diff = u_n^d - tau_r^h + tau_l^h + b_w (alpha_r' - alpha_l')   (required tau_r^b - tau_l^b)
    f = min(1, V / T_d),  V = (l^2 + theta~^2) / 2                   (ROCB, eq. 19)
    tau^b = OCB(alpha_l', alpha_r', clamp(f diff, N))                (best effort, eqs. 10-18)
    levels = the brake model's inversion of tau^b                     (eq. 9 inverted)

The OCB boxes and the inversion are the brake model's (``controllers.brakes``): b_max |alpha'|
and b^b / b_max for the paper's viscous brake, the friction capacity and |tau^b| / capacity for
an electromagnetic one.

Infeasibility policies:
- ``best_effort`` (the paper's choice): the allocation above, always.
- ``stop_and_release``: when the required torque is infeasible while the walker moves, engage the
  holding brake on both wheels for ``hold_time``, then release and track with best effort for at
  least ``release_time`` before another stop can trigger (so the person can start walking again).
  A viscous brake cannot hold a wheel at rest (its torque vanishes with the wheel speed: a pushed
  wheel settles at alpha' = tau^h / (b_w + b_max)), so with it the stop needs the plant's separate
  holding lock; a friction brake at full level holds by itself, up to its capacity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar, Literal, NamedTuple

import numpy as np

from friwalk_mj.controllers.allocation import rocb_factor, rocb_factor_batch
from friwalk_mj.controllers.brakes import BrakeModel, by_kind
from friwalk_mj.controllers.following import (
    FollowingGains,
    FollowingInputs,
    FollowingOutput,
    follow,
    follow_batch,
)
from friwalk_mj.controllers.interface import (
    BatchAction,
    BatchObservation,
    BrakeAction,
    ControllerContext,
    Observation,
)
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.validation import InvalidParameter, one_of, up_to, within
from friwalk_mj.controllers.walker import WalkerParams, body_velocity

InfeasibilityPolicy = Literal["best_effort", "stop_and_release"]
POLICIES: tuple[str, ...] = ("best_effort", "stop_and_release")


# Ranges of GuidanceParams: a T_d of 50 is a tunnel 20 m wide (|l| <= sqrt(2 T_d)), beyond which
# the guidance never acts; holding and filtering longer than a minute or ten seconds is no
# guidance a walking person would notice as such.
MAX_T_D = 50.0
_LIMITS = {
    "gamma": (0.0, 1.0, ""),
    "hold_time": (0.0, 60.0, "s"),
    "release_time": (0.0, 60.0, "s"),
    "v_dot_time_constant": (0.0, 10.0, "s"),
    "thrust_time_constant": (0.0, 10.0, "s"),
}


@dataclass(frozen=True)
class GuidanceParams:
    """Parameters of the brake guidance.

    Attributes:
        T_d: comfort threshold on V = (l^2 + theta~^2)/2; full authority at V >= T_d [m^2 ~ rad^2].
        gamma: OCB tie-break for mixed wheel-speed signs, 1 = least left brake, 0 = least right.
        gains: eq. 7 gains of the guidance law (different from the person's). Their ``k5``,
            ``k8`` and ``v_d`` shape only the forward input u_f and the speed term of V_d,
            which brakes that steer do not give: the guidance tracks u_n only, at the speed
            the person walks, so these three change nothing here.
        policy: when the required torque is infeasible: ``best_effort`` (the paper's: the
            nearest feasible torque) or ``stop_and_release`` (hold both wheels for
            ``hold_time``, then best effort for at least ``release_time``).
        hold_time: stop-and-release: how long both brakes hold [s].
        release_time: stop-and-release: best-effort time after a release before the next stop [s].
        v_dot_time_constant: low-pass time constant of the v' fed to omega_d' [s]. Raw v' reacts
            within one tick to the brakes themselves and makes the loop chatter.
        thrust_time_constant: low-pass time constant of the human torque difference
            tau_r^h - tau_l^h that enters the required difference [s]; 0 (the paper's) uses each
            tick's estimate as it is. A few hundredths of a second smooth the brake levels that
            the estimate's noise makes buzz, at the cost of that much lag behind the push.
    """

    T_d: float = 0.5
    gamma: float = 1.0
    gains: FollowingGains = field(default_factory=FollowingGains)
    policy: InfeasibilityPolicy = "best_effort"
    hold_time: float = 2.0
    release_time: float = 2.0
    v_dot_time_constant: float = 0.3
    thrust_time_constant: float = 0.0

    def __post_init__(self) -> None:
        up_to("guidance", "T_d", self.T_d, MAX_T_D, "m^2 ~ rad^2")
        if not isinstance(self.gains, FollowingGains):
            raise InvalidParameter(
                f"guidance.gains must be FollowingGains, got {type(self.gains).__name__}"
            )
        one_of("guidance", "policy", self.policy, POLICIES)
        within("guidance", self, _LIMITS)


class GuidanceContext(NamedTuple):
    """What a controller knows of its walker, fixed for a run.

    walker: the nominal walker's parameters; path: the path to follow; brake: the brake model;
    dt: control period [s]; speed_resolution: one encoder count per control period [rad/s]
    (below it a wheel counts as at rest).
    """

    walker: WalkerParams
    path: Path
    brake: BrakeModel
    dt: float
    speed_resolution: float


class GuidanceState(NamedTuple):
    """Explicit controller state: virtual target, v' filter, stop-and-release timers."""

    t: float
    s: float
    v_prev: float
    v_dot: float
    hold_until: float = -math.inf
    release_until: float = -math.inf
    thrust_difference: float | None = None


class GuidanceInputs(NamedTuple):
    """What the walker measures or estimates at one tick.

    x, y [m], theta [rad]: localisation; wheel speeds [rad/s]; the thrust on the wheels
    (``tau_h``: the person's torques, plus gravity's on a slope) [N m].
    """

    x: float
    y: float
    theta: float
    wheel_speed_left: float
    wheel_speed_right: float
    tau_h_left: float
    tau_h_right: float


class GuidanceOutput(NamedTuple):
    """Brake command and diagnostics of one tick.

    level_left, level_right: brake levels in [0, 1]; hold: holding brake on;
    tau_b_left, tau_b_right: allocated brake torques [N m]; brake_difference: the required
    tau_r^b - tau_l^b before ROCB scaling [N m]; f: ROCB factor; feasible: f times it was inside
    N; V: (l^2 + theta~^2)/2 at the virtual target; law: the eq. 7 output.
    """

    level_left: float
    level_right: float
    hold: bool
    tau_b_left: float
    tau_b_right: float
    brake_difference: float
    f: float
    feasible: bool
    V: float
    law: FollowingOutput


def _state_row(state: GuidanceState) -> tuple[float, ...]:
    """The state as step_batch gathers it: its fields, a NaN thrust difference for None, and
    1.0 when there is one."""
    thrust = state.thrust_difference
    return (
        *state[:6],
        math.nan if thrust is None else thrust,
        0.0 if thrust is None else 1.0,
    )


def initial_state(path: Path, x: float, y: float) -> GuidanceState:
    """State at rest with the virtual target where a walk from (x, y) starts on the path
    (``Path.project_start``)."""
    return GuidanceState(t=0.0, s=path.project_start(x, y), v_prev=0.0, v_dot=0.0)


# Inputs beyond these are not a walker's state but a broken sensor or estimate: the tick
# releases the brakes instead of computing with them (positions [m], speeds [rad/s], torques
# [N m]; each is orders of magnitude beyond anything physical, and keeps float arithmetic far
# from overflow).
_POSITION_BOUND, _SPEED_BOUND, _TORQUE_BOUND = 1e6, 1e4, 1e5
_NO_LAW = FollowingOutput(*(math.nan,) * 10)


def _plausible(inputs: GuidanceInputs) -> bool:
    """All of pose, wheel speeds and torques finite and within bounds (False for NaN)."""
    p, w, t = _POSITION_BOUND, _SPEED_BOUND, _TORQUE_BOUND
    return (
        abs(inputs.x) <= p and abs(inputs.y) <= p and abs(inputs.theta) <= p
        and abs(inputs.wheel_speed_left) <= w and abs(inputs.wheel_speed_right) <= w
        and abs(inputs.tau_h_left) <= t and abs(inputs.tau_h_right) <= t
    )  # fmt: skip


def _released(state: GuidanceState, dt: float) -> tuple[GuidanceState, GuidanceOutput]:
    """The safe output for an input that cannot be a walker's state: both brakes released."""
    nan = math.nan
    output = GuidanceOutput(0.0, 0.0, False, 0.0, 0.0, nan, nan, False, nan, _NO_LAW)
    return state._replace(t=state.t + dt), output


def guidance_step(
    params: GuidanceParams,
    context: GuidanceContext,
    state: GuidanceState,
    inputs: GuidanceInputs,
) -> tuple[GuidanceState, GuidanceOutput]:
    """One control tick: returns the next state and this tick's command.

    A non-finite or implausible input (beyond the ``_*_BOUND`` values) gives the safe output: both
    brakes released, NaN diagnostics, the state unchanged but for its clock.
    """
    dt = context.dt
    if not _plausible(inputs):
        return _released(state, dt)
    walker, brake, resolution = context.walker, context.brake, context.speed_resolution
    w_l, w_r = inputs.wheel_speed_left, inputs.wheel_speed_right
    v, omega = body_velocity(w_l, w_r, walker.r, walker.d)

    alpha = dt / (params.v_dot_time_constant + dt)
    v_dot = state.v_dot + alpha * ((v - state.v_prev) / dt - state.v_dot)

    law = follow(
        context.path,
        state.s,
        FollowingInputs(inputs.x, inputs.y, inputs.theta, v, omega, v_dot),
        params.gains,
        walker,
    )
    thrust = inputs.tau_h_right - inputs.tau_h_left
    if params.thrust_time_constant > 0.0 and state.thrust_difference is not None:
        beta = dt / (params.thrust_time_constant + dt)
        thrust = state.thrust_difference + beta * (thrust - state.thrust_difference)
    difference = law.u_n - thrust + walker.b_w * (w_r - w_l)
    V = 0.5 * (law.l * law.l + law.theta_tilde * law.theta_tilde)
    f = rocb_factor(law.l, law.theta_tilde, params.T_d)
    w_l, w_r = brake.acting_speeds(w_l, w_r, inputs.tau_h_left, inputs.tau_h_right, resolution)
    torques = brake.allocate(w_l, w_r, f * difference, params.gamma, resolution)

    t = state.t
    hold_until, release_until = state.hold_until, state.release_until
    if params.policy == "stop_and_release":
        moving = abs(v) >= walker.r * resolution
        if t >= hold_until and t >= release_until and not torques.feasible and moving:
            hold_until = t + params.hold_time
            release_until = hold_until + params.release_time
    hold = t < hold_until

    if hold:
        level_l = level_r = 1.0
        tau_l, tau_r = brake.full_torques(w_l, w_r)
    else:
        tau_l, tau_r = torques.tau_left, torques.tau_right
        level_l, level_r = brake.levels(tau_l, tau_r, w_l, w_r, resolution)

    output = GuidanceOutput(
        level_left=level_l,
        level_right=level_r,
        hold=hold,
        tau_b_left=tau_l,
        tau_b_right=tau_r,
        brake_difference=difference,
        f=f,
        feasible=torques.feasible,
        V=V,
        law=law,
    )
    new_state = GuidanceState(
        t=t + dt,
        s=state.s + law.s_dot * dt,
        v_prev=v,
        v_dot=v_dot,
        hold_until=hold_until,
        release_until=release_until,
        thrust_difference=thrust,
    )
    return new_state, output


class PaperController:
    """The paper's guidance (eq. 7, ROCB, OCB with best effort) as a controller (``paper``).

    ``context.params`` is its :class:`GuidanceParams`. The virtual target starts where a
    walk from the first observed pose begins (``Path.project_start``). The thrust it works against is everything but the
    brakes and the rolling resistance, the person's torques plus gravity's on a slope
    (``Observation.tau_h + tau_g``; docs/method.md, section 7). While the observation says the
    wheels slip, both brakes are released (levels 0, no hold) after the tick is computed as
    usual (so the target and the v' filter go on): a brake on a skidding wheel only makes it
    skid more, and braking the other wheel alone would turn the walker the wrong way; the
    guidance takes over again at the first tick without slip. Diagnostics per tick: the target before the tick
    (``target_s`` [m]) and the errors there (``target_l`` [m], ``target_theta_tilde`` [rad],
    ``V_target``), the law's Lyapunov function ``V_d`` and torque difference ``u_n_d`` [N m], the
    required brake difference before ROCB ``brake_difference`` [N m], the ROCB factor ``f`` and
    ``infeasible`` (1 when best effort was needed).

    :meth:`step_batch` is the vectorised form (docs/method.md, section 13); the batched engine
    calls it for groups of at least :attr:`batch_from` walkers.
    """

    batch_from: ClassVar[int] = 64
    """Inside the batched loop (``bench_batch``'s ``batch.controller_stage_us``: the physics
    between two calls leaves the caches cold) one ``step_batch`` call cost 52, 22 and 12 us per
    walker at N = 8, 32 and 128 against 14-17 us for the scalar steps: a fixed ~0.4 ms per call
    plus ~9 us per walker, so it pays from about 0.4 ms / (14 - 9) us ~ 80 walkers (an earlier
    run: ~60). Near the crossover both cost the same, so the exact figure matters little."""

    def __init__(self, context: ControllerContext) -> None:
        if not isinstance(context.params, GuidanceParams):
            raise InvalidParameter(
                f"the paper controller needs GuidanceParams, got {type(context.params).__name__}"
            )
        self.params = context.params
        self.context = GuidanceContext(
            context.walker, context.path, context.brake, context.dt, context.speed_resolution
        )
        self.state: GuidanceState | None = None
        p, w = self.params, context.walker
        # The constants in the order step_batch takes them (params and walker are frozen; the
        # row names are _constants' below).
        self._constants = (
            *p.gains.as_tuple(), p.T_d, p.gamma, float(p.policy == "stop_and_release"),
            p.hold_time, p.release_time, p.v_dot_time_constant, p.thrust_time_constant,
            w.r, w.d, w.b_w, w.a_f, w.a_n, context.dt, context.speed_resolution,
        )  # fmt: skip

    def reset(self) -> None:
        self.state = None

    def step(self, obs: Observation) -> BrakeAction:
        if self.state is None:
            self.state = initial_state(self.context.path, obs.x, obs.y)
        previous = self.state
        inputs = GuidanceInputs(
            obs.x, obs.y, obs.theta, obs.wheel_speed_left, obs.wheel_speed_right,
            obs.tau_h_left + obs.tau_g_left, obs.tau_h_right + obs.tau_g_right,
        )  # fmt: skip
        self.state, out = guidance_step(self.params, self.context, previous, inputs)
        law = out.law
        released = obs.slip
        return BrakeAction(
            0.0 if released else out.level_left,
            0.0 if released else out.level_right,
            out.hold and not released,
            {
                "target_s": previous.s,
                "target_l": law.l,
                "target_theta_tilde": law.theta_tilde,
                "V_target": out.V,
                "V_d": law.V_d,
                "u_n_d": law.u_n,
                "brake_difference": out.brake_difference,
                "f": out.f,
                "infeasible": 0.0 if out.feasible else 1.0,
            },
        )

    @classmethod
    def step_batch(
        cls, controllers: Sequence[PaperController], obs: BatchObservation
    ) -> BatchAction:
        """:meth:`step` for N controllers at once (``controllers.interface.BatchController``).

        :func:`guidance_step` on (N,) arrays, each walker with its own parameters, walker, path
        and brake: the Frenet errors per walker on its own path, the brake models by class
        (``BrakeModel.*_batch``), every equation the scalar one's operations in the same order
        (``follow_batch``, ``allocate_boxes_batch``), so each walker's action and state equal
        :meth:`step`'s to the bit. Implausible inputs release their walkers as in
        :func:`_released`; the states are written back only once everything is computed.
        """
        n = len(controllers)
        previous = [
            c.state if c.state is not None else initial_state(c.context.path, x, y)
            for c, x, y in zip(controllers, obs.x.tolist(), obs.y.tolist(), strict=True)
        ]
        const = _constants(controllers)
        state = np.array([_state_row(st) for st in previous], dtype=float).reshape(n, 8).T
        tau_h_l = obs.tau_h_left + obs.tau_g_left
        tau_h_r = obs.tau_h_right + obs.tau_g_right
        p_, w_, q_ = _POSITION_BOUND, _SPEED_BOUND, _TORQUE_BOUND
        with np.errstate(invalid="ignore"):
            plausible = (
                (np.abs(obs.x) <= p_) & (np.abs(obs.y) <= p_) & (np.abs(obs.theta) <= p_)
                & (np.abs(obs.wheel_speed_left) <= w_) & (np.abs(obs.wheel_speed_right) <= w_)
                & (np.abs(tau_h_l) <= q_) & (np.abs(tau_h_r) <= q_)
            )  # fmt: skip
        columns = (obs.x, obs.y, obs.theta, obs.wheel_speed_left, obs.wheel_speed_right)
        if plausible.all():  # the usual tick: no copies
            out, new = _guidance_batch(controllers, const, state, (*columns, tau_h_l, tau_h_r))
        else:
            # Implausible walkers: _released's output, the state unchanged but for the clock.
            k = np.flatnonzero(plausible)
            inside = [controllers[i] for i in k.tolist()]
            nan = np.full(n, math.nan)
            out = {name: nan for name in _OUTPUTS}
            out["level_left"], out["level_right"] = np.zeros(n), np.zeros(n)
            out["hold"], out["feasible"] = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
            new = state.copy()
            if inside:
                sub, new_sub = _guidance_batch(
                    inside,
                    const[:, k],
                    state[:, k],
                    tuple(column[k] for column in (*columns, tau_h_l, tau_h_r)),
                )
                for name, values in sub.items():
                    out[name] = out[name].copy()
                    out[name][k] = values
                new[:, k] = new_sub
            new[0] = state[0] + const[_DT]
        rows = zip(*new.tolist(), strict=True)
        for c, (tt, ss, vp, vd, hu, ru, th, has) in zip(controllers, rows, strict=True):
            c.state = GuidanceState(tt, ss, vp, vd, hu, ru, th if has else None)
        released = obs.slip
        return BatchAction(
            np.where(released, 0.0, out["level_left"]),
            np.where(released, 0.0, out["level_right"]),
            out["hold"] & ~released,
            {
                "target_s": state[1],
                "target_l": out["l"],
                "target_theta_tilde": out["theta_tilde"],
                "V_target": out["V"],
                "V_d": out["V_d"],
                "u_n_d": out["u_n"],
                "brake_difference": out["brake_difference"],
                "f": out["f"],
                "infeasible": np.where(out["feasible"], 0.0, 1.0),
            },
        )


# The rows of PaperController._constants (and of _constants' array) by name.
_N_CONSTANTS = 24
_T_D, _GAMMA, _STOP, _HOLD, _RELEASE, _V_DOT_TC, _THRUST_TC = range(10, 17)
_R, _D, _B_W, _A_F, _A_N, _DT, _RESOLUTION = range(17, 24)
_OUTPUTS = ("level_left", "level_right", "hold", "l", "theta_tilde", "V", "V_d", "u_n",
            "brake_difference", "f", "feasible")  # fmt: skip


def _constants(controllers: Sequence[PaperController]) -> np.ndarray:
    """The controllers' constants as a (24, N) array, row by row in ``_constants``' order."""
    rows = [c._constants for c in controllers]
    return np.array(rows, dtype=float).reshape(len(rows), _N_CONSTANTS).T


def _guidance_batch(
    controllers: Sequence[PaperController],
    const: np.ndarray,
    state: np.ndarray,
    inputs: tuple[np.ndarray, ...],
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """:func:`guidance_step` for N walkers with plausible inputs: (outputs by ``_OUTPUTS``
    name, the next state as an (8, N) array of ``_state_row`` rows)."""
    x, y, theta, w_l, w_r, tau_h_l, tau_h_r = inputs
    t, s, v_prev, v_dot_prev, hold_until, release_until, thrust_prev, has_thrust = state
    dt, r, resolution = const[_DT], const[_R], const[_RESOLUTION]
    v = r * (w_r + w_l) / 2.0
    omega = r * (w_r - w_l) / const[_D]
    alpha = dt / (const[_V_DOT_TC] + dt)
    v_dot = v_dot_prev + alpha * ((v - v_prev) / dt - v_dot_prev)
    law = follow_batch(
        [c.context.path for c in controllers],
        s, x, y, theta, v, omega, v_dot, const[:10], const[_A_F], const[_A_N],
    )  # fmt: skip
    thrust = tau_h_r - tau_h_l
    thrust_tc = const[_THRUST_TC]
    filtered = (thrust_tc > 0.0) & (has_thrust != 0.0)
    if filtered.any():
        beta = dt / (thrust_tc + dt)
        thrust = np.where(filtered, thrust_prev + beta * (thrust - thrust_prev), thrust)
    difference = law.u_n - thrust + const[_B_W] * (w_r - w_l)
    V = 0.5 * (law.l * law.l + law.theta_tilde * law.theta_tilde)
    f = rocb_factor_batch(law.l, law.theta_tilde, const[_T_D])
    request = f * difference
    brakes = [c.context.brake for c in controllers]
    feasible, level_l, level_r = by_kind(
        brakes, _brake_batch, w_l, w_r, tau_h_l, tau_h_r, request, const[_GAMMA], resolution
    )
    moving = np.abs(v) >= r * resolution
    stop = (const[_STOP] != 0.0) & (t >= hold_until) & (t >= release_until) & ~feasible & moving
    if stop.any():
        hold_until = np.where(stop, t + const[_HOLD], hold_until)
        release_until = np.where(stop, hold_until + const[_RELEASE], release_until)
    hold = t < hold_until
    out = {
        "level_left": np.where(hold, 1.0, level_l),
        "level_right": np.where(hold, 1.0, level_r),
        "hold": hold,
        "l": law.l,
        "theta_tilde": law.theta_tilde,
        "V": V,
        "V_d": law.V_d,
        "u_n": law.u_n,
        "brake_difference": difference,
        "f": f,
        "feasible": feasible,
    }
    new = np.array(
        (t + dt, s + law.s_dot * dt, v, v_dot, hold_until, release_until, thrust,
         np.ones_like(t)),
    )  # fmt: skip
    return out, new


def _brake_batch(
    kind: type[BrakeModel],
    brakes: Sequence[BrakeModel],
    w_l: np.ndarray,
    w_r: np.ndarray,
    tau_h_l: np.ndarray,
    tau_h_r: np.ndarray,
    request: np.ndarray,
    gamma: np.ndarray,
    resolution: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The brake part of :func:`guidance_step` for brakes of one batch kind: (feasible,
    level_left, level_right) before the hold."""
    w_l, w_r = kind.acting_speeds_batch(brakes, w_l, w_r, tau_h_l, tau_h_r, resolution)
    tau_l, tau_r, feasible = kind.allocate_batch(brakes, w_l, w_r, request, gamma, resolution)
    level_l, level_r = kind.levels_batch(brakes, tau_l, tau_r, w_l, w_r, resolution)
    return feasible, level_l, level_r
