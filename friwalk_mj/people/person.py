"""Scripted people: how hard, and where, the person pushes the handles (docs/method.md, 9).

Every person returns forward handle forces in the body frame, bounded to what a person pushes
on a rollator (``push_max`` forward, ``pull_max`` backward per handle, in newtons; measured
rollator pushing forces are tens of newtons). Each tick the person

1. sees the walker (``people.perception``): the true state, or the state of its reaction delay
   ago with a misjudged pose;
2. pushes by its kind, on what it sees:

   - ``cooperative`` (the paper's first experiment): eq. 7 with its own gains and desired speed;
     the law's (u_f, u_n) is taken as the *total* wheel torque the person wants, so the person
     also supplies the rolling resistance b_w alpha' it feels all the time, and holds the
     walker's weight along a slope as it pushes through that resistance (on a floor tilted by
     ``slope``, the generalised torques Q_g of the force m g sin(slope) along world +x at the
     centre of mass, ``controllers.walker.centre_of_mass_torques``: it pushes harder uphill and
     holds the walker back downhill, so that it keeps its pace); it does not anticipate the
     brakes (they are the guidance's suggestion, which the person yields to).
     Two sinusoids in quadrature of ``disturbance_amplitude`` [N m] are added to the wheel
     torques (for every cooperative kind).
   - ``uncooperative`` (the paper's Fig. 8): regulates its speed like the cooperative person but
     wants to walk away from the path, at ``divergence_angle`` to it on the side it is on
     (sigma = +1 left of the path, l >= 0, else -1). It turns towards that heading as hard as it
     can: omega_goal = k3 wrap(theta_d(s) + sigma psi - theta), and the turning torque is
     u_n^h = B clip((omega_goal - omega) / (0.1 k3), -1, 1), at its bound B once the heading is
     more than ~0.1 rad off, with the bound swinging sinusoidally, B = A (3 + sin(2 pi f t)) / 4,
     between A/2 and A. Unguided, it leaves the path for good along a straight line; guided,
     the brakes must out-torque a push of A.
   - ``drifting``: cooperative, but its attention lapses at random times (``people.episodes``,
     Poisson onsets, mean attentive time ``lapse_interval``, lapses of ``lapse_duration``):
     during a lapse it stops steering (u_n = 0, an even push), keeping its speed.
   - ``corner_cutting``: cooperative speed, steering by pure pursuit of the path point
     ``lookahead`` ahead (``people.corners``).
   - ``stop_and_go``: cooperative, but stops to rest now and then (walks ``walk_time`` and
     stops ``stop_time``, each within +-50 %): while stopped its desired speed is 0 and its speed gain
     :data:`STOPPING_GAIN`, so it pulls the walker to rest within about a second and holds it
     there, then walks on.
   - ``steady``: a constant forward force on each handle (for tests).

3. makes up the share ``resistance`` of the brakes' drag it feels (``people.resistance``);
4. adds the oscillation of its steps (``people.gait``);
5. bounds the forces by its limits, scaled by what fatigue leaves of them (``people.fatigue``).

All the person's random choices come from its generator: the disturbance phase is its first
draw (the paper's person makes no other), then four generators are spawned from it, in order
for the population draw, the perception errors, the gait phases and the episodes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from friwalk_mj.controllers import exact
from friwalk_mj.controllers.angles import wrap_angle, wrap_angles_exact
from friwalk_mj.controllers.following import FollowingInputs, follow, follow_batch
from friwalk_mj.controllers.path import Path
from friwalk_mj.controllers.validation import InvalidParameter
from friwalk_mj.controllers.walker import (
    GRAVITY,
    WalkerParams,
    centre_of_mass_torques,
    handle_matrix,
    wheel_torques_to_handle_forces,
)
from friwalk_mj.people.corners import pursuit_turn
from friwalk_mj.people.episodes import Episodes
from friwalk_mj.people.fatigue import Fatigue
from friwalk_mj.people.gait import Gait
from friwalk_mj.people.params import COOPERATIVE_KINDS, PersonParams
from friwalk_mj.people.perception import Perception
from friwalk_mj.people.population import SampledPerson, sample
from friwalk_mj.people.resistance import resisting_torque
from friwalk_mj.plant import GroundTruth, HandleForces

# A person halts a rollator within a step or two: at 4 /s the speed falls from 0.6 m/s to
# 0.02 m/s in 0.85 s, pulling 23 N in all at first (within the pull limits).
STOPPING_GAIN = 4.0  # [1/s]


def sample_person(params: PersonParams, rng: np.random.Generator) -> SampledPerson | None:
    """The population draw a person with ``params`` makes from its (fresh) generator ``rng``,
    or None when ``params.population`` is ``none``; :class:`Person` makes the same one."""
    if params.population == "none":
        return None
    return sample(params, rng.spawn(1)[0])


class Person:
    """A person walking with the walker, with explicit state (its own virtual target s)."""

    batch_from: ClassVar[int | None] = 48
    """Inside the loop (``bench_batch``'s ``batch.person_stage_us``, two runs on a busy
    machine) the person stage cost 41 / 30, 13 / 11 and 7.9 / 8.8 us per walker with
    :meth:`step_batch` at N = 8, 32 and 128 against 16 / 12, 15 / 13 and 17 / 16 us by
    :meth:`step`; on a quiet one (the same clock by hand) 26, 11 and 6 against 12, 9.5 and
    9 us: a fixed ~0.2 ms per call (eq. 7's chain and the rest on arrays) and ~4 us per
    walker, paying from some 30-45 walkers."""

    def __init__(
        self,
        params: PersonParams,
        path: Path,
        walker: WalkerParams,
        dt: float,
        rng: np.random.Generator,
        s0: float,
        slope: float = 0.0,
    ) -> None:
        """A person with ``params`` walking the walker ``walker`` (as it is: payload included)
        along ``path`` every ``dt`` [s] from the target ``s0`` [m], on a floor of ``slope``
        [rad] (downhill towards world +x, as ``WalkerSpec.slope``); ``rng``: its generator."""
        # The disturbance phase: the first draw from the scenario's person generator.
        self._phase = float(rng.uniform(0.0, 2.0 * math.pi))
        population_rng, perception_rng, gait_rng, episode_rng = rng.spawn(4)
        self.sampled: SampledPerson | None = None
        """The population draw, when the person comes from one."""
        if params.population != "none":
            self.sampled = sample(params, population_rng)
            params = self.sampled.params
        self.params = params
        """The person's parameters (the population's draw, when there is one)."""
        self._path = path
        self._walker = walker
        self._dt = dt
        self._s = s0
        self._weight = walker.m_body * GRAVITY * math.sin(slope)  # along world +x [N]
        p = params
        self._perception = (
            None if p.perception.ideal else Perception(p.perception, dt, perception_rng)
        )
        self._gait = (
            Gait(p.gait, dt, float(gait_rng.uniform(0.0, 2.0 * math.pi))) if p.gait.active else None
        )
        self._fatigue = Fatigue(p.fatigue, p.push_max, dt) if p.fatigue.rate > 0.0 else None
        self.episodes: Episodes | None = None
        """drifting: the attention lapses; stop_and_go: the stops (their ``history``)."""
        if p.kind == "drifting":
            self.episodes = Episodes(p.lapse_interval, p.lapse_duration, episode_rng, poisson=True)
        elif p.kind == "stop_and_go":
            self.episodes = Episodes(p.walk_time, p.stop_time, episode_rng, poisson=False)
        self._resting_gains = dataclasses.replace(p.gains, v_d=0.0, k5=STOPPING_GAIN)
        # What step_batch takes of a person it steps on arrays (None: it takes step).
        self._vector: tuple[float, ...] | None = None
        if (
            p.kind in VECTOR_KINDS
            and self._perception is None
            and self._gait is None
            and self._fatigue is None
        ):
            self._vector = (
                *p.gains.as_tuple(), walker.a_f, walker.a_n, walker.b_w, walker.r, walker.d,
                walker.handle_y, dt, 1.0 if p.kind == "uncooperative" else 0.0,
                p.divergence_angle, p.push_amplitude, p.push_frequency,
                p.disturbance_amplitude if p.kind in COOPERATIVE_KINDS else 0.0,
                p.disturbance_frequency, self._phase, p.resistance, p.pull_max, p.push_max,
                self._weight, walker.a,
            )  # fmt: skip

    def _desired_torques(self, seen: GroundTruth, t: float) -> tuple[float, float]:
        """Human wheel torques (tau_l^h, tau_r^h) [N m] before the force bounds, pushing on what
        the person sees at time t [s]; advances the person's virtual target by one period."""
        p, w = self.params, self._walker
        if p.kind == "steady":
            return p.steady_force * w.r, p.steady_force * w.r
        pose = seen.pose
        gains = p.gains
        episode = self.episodes is not None and self.episodes.active(t)
        if p.kind == "stop_and_go" and episode:
            gains = self._resting_gains
        out = follow(
            self._path,
            self._s,
            FollowingInputs(pose.x, pose.y, pose.theta, seen.v, seen.omega),
            gains,
            w,
        )
        self._s += out.s_dot * self._dt
        u_f, u_n = out.u_f, out.u_n
        if p.kind == "uncooperative":
            sigma = 1.0 if out.l >= 0.0 else -1.0
            goal = self._path.heading(self._s) + sigma * p.divergence_angle
            omega_goal = p.gains.k3 * wrap_angle(goal - pose.theta)
            bound = p.push_amplitude * (3.0 + math.sin(2 * math.pi * p.push_frequency * t)) / 4
            # As hard as it can: the full bound once the yaw-rate error exceeds what ~0.1 rad of
            # heading error asks for, proportional below (no chatter at its goal heading).
            u_n = bound * min(max((omega_goal - seen.omega) / (0.1 * p.gains.k3), -1.0), 1.0)
        elif p.kind == "drifting" and episode:
            u_n = 0.0
        elif p.kind == "corner_cutting":
            u_n = pursuit_turn(
                self._path,
                self._s,
                p.lookahead,
                pose.x,
                pose.y,
                pose.theta,
                seen.v,
                seen.omega,
                p.gains.k4,
                w,
            )
        tau_l = 0.5 * (u_f - u_n) + w.b_w * seen.wheel_speed_left
        tau_r = 0.5 * (u_f + u_n) + w.b_w * seen.wheel_speed_right
        if self._weight != 0.0:
            f_x = self._weight * math.cos(pose.theta)
            f_y = -self._weight * math.sin(pose.theta)
            g_l, g_r = centre_of_mass_torques(f_x, f_y, w.a, w.r, w.d)
            tau_l -= g_l
            tau_r -= g_r
        if p.kind in COOPERATIVE_KINDS and p.disturbance_amplitude > 0.0:
            angle = 2 * math.pi * p.disturbance_frequency * t + self._phase
            tau_l += p.disturbance_amplitude * math.sin(angle)
            tau_r += p.disturbance_amplitude * math.cos(angle)
        if p.resistance > 0.0:
            extra = resisting_torque(p.resistance, seen.tau_b_left, seen.tau_b_right)
            tau_l += extra
            tau_r += extra
        return tau_l, tau_r

    @property
    def batchable(self) -> bool:
        """Whether :meth:`step_batch` computes this person on arrays: the cooperative and
        uncooperative kinds (:data:`VECTOR_KINDS`) seeing the truth as it is, with neither gait
        nor fatigue (so never a person drawn from a population, which always has a reaction
        delay and a gait), of this class's own pushing (a subclass that changes it is not).
        The batched engine steps the others one by one."""
        cls = type(self)
        return (
            self._vector is not None
            and cls.step is Person.step
            and cls._desired_torques is Person._desired_torques
        )

    @classmethod
    def step_batch(
        cls, people: Sequence[Person], truths: Sequence[GroundTruth]
    ) -> list[HandleForces]:
        """:meth:`step` of N :attr:`batchable` people at once, each seeing its own ``truth``:
        the same forces and target points, to the bit. Eq. 7 by
        :func:`~friwalk_mj.controllers.following.follow_batch`, the rest of
        :meth:`_desired_torques` and the force bounds by the same operations in the same order
        on (N,) arrays, the sines from ``math`` per element; the target points are written back
        once everything is computed. (A time of +-inf, where ``math.sin`` raises in
        :meth:`step`, gives NaN forces here; simulated time is finite.)

        Raises:
            InvalidParameter: a person is not batchable (before anything changes).
        """
        for person in people:
            if not person.batchable:
                raise InvalidParameter(
                    f"a {person.params.kind} person that is not batchable (perception errors, "
                    "gait, fatigue, or a subclass's own push) is stepped by step, not step_batch"
                )
        return _push_batch(people, truths)

    def step(self, truth: GroundTruth) -> HandleForces:
        """One control period: the handle forces the person applies, seeing ``truth``."""
        seen = truth if self._perception is None else self._perception.see(truth)
        tau_l, tau_r = self._desired_torques(seen, truth.t)
        (f_l, _), (f_r, _) = wheel_torques_to_handle_forces(tau_l, tau_r, self._walker)
        if self._gait is not None:
            f_l, f_r = self._gait.apply(f_l, f_r, truth.t)
        lo, hi = -self.params.pull_max, self.params.push_max
        if self._fatigue is not None:
            lo, hi = lo * self._fatigue.reserve, hi * self._fatigue.reserve
        f_l, f_r = min(max(f_l, lo), hi), min(max(f_r, lo), hi)
        if self._fatigue is not None:
            self._fatigue.spend(f_l, f_r)
        return HandleForces(left=(f_l, 0.0), right=(f_r, 0.0), down=self.params.lean_force)


VECTOR_KINDS = frozenset({"cooperative", "uncooperative"})
"""The kinds :meth:`Person.step_batch` computes on arrays (without perception errors, gait or
fatigue); the others' episodes and pursuit stay per person."""


def _push_batch(people: Sequence[Person], truths: Sequence[GroundTruth]) -> list[HandleForces]:
    """:meth:`Person.step` on (N,) arrays for N people of :data:`VECTOR_KINDS` (their
    ``_vector`` constants), advancing their target points."""
    rows = [
        (*person._vector, person._s, t.t, *t.pose, t.v, t.omega,  # type: ignore[misc]
         t.wheel_speed_left, t.wheel_speed_right, t.tau_b_left, t.tau_b_right)
        for person, t in zip(people, truths, strict=True)
    ]  # fmt: skip
    columns = np.array(rows, dtype=float).T
    gains = columns[:10]
    (a_f, a_n, b_w, r, d, h, dt, uncooperative, psi, amplitude, frequency, disturbance,
     disturbance_frequency, phase, resistance, pull_max, push_max, weight, a_com, s, t, x, y,
     theta, v, omega, w_l, w_r, tau_b_l, tau_b_r) = columns[10:]  # fmt: skip
    k3, k5, v_d = gains[2], gains[4], gains[9]
    paths = [person._path for person in people]
    with np.errstate(all="ignore"):
        u_f = -k5 * (v - v_d) / a_f  # as follow() takes v' = a_f u_f
        law = follow_batch(paths, s, x, y, theta, v, omega, a_f * u_f, gains, a_f, a_n)
        s = s + law.s_dot * dt
        u_n = law.u_n
        turning = uncooperative != 0.0
        if turning.any():
            sigma = np.where(law.l >= 0.0, 1.0, -1.0)
            heading = np.array(
                [path.heading(sk) for path, sk in zip(paths, s.tolist(), strict=True)]
            )
            omega_goal = k3 * wrap_angles_exact(heading + sigma * psi - theta)
            bound = amplitude * (3.0 + exact.sin(2 * math.pi * frequency * t)) / 4
            turn = bound * _clip((omega_goal - omega) / (0.1 * k3), -1.0, 1.0)
            u_n = np.where(turning, turn, u_n)
        tau_l = 0.5 * (law.u_f - u_n) + b_w * w_l
        tau_r = 0.5 * (law.u_f + u_n) + b_w * w_r
        sloped = weight != 0.0
        if sloped.any():
            f_x = weight * exact.cos(theta)
            f_y = -weight * exact.sin(theta)
            g_l, g_r = centre_of_mass_torques(f_x, f_y, a_com, r, d)
            tau_l = np.where(sloped, tau_l - g_l, tau_l)
            tau_r = np.where(sloped, tau_r - g_r, tau_r)
        disturbed = disturbance > 0.0
        if disturbed.any():
            angle = 2 * math.pi * disturbance_frequency * t + phase
            tau_l = np.where(disturbed, tau_l + disturbance * exact.sin(angle), tau_l)
            tau_r = np.where(disturbed, tau_r + disturbance * exact.cos(angle), tau_r)
        resisting = resistance > 0.0
        if resisting.any():
            extra = resisting_torque(resistance, tau_b_l, tau_b_r)
            tau_l = np.where(resisting, tau_l + extra, tau_l)
            tau_r = np.where(resisting, tau_r + extra, tau_r)
        a, b, det = handle_matrix(r, d, h)
        f_l = _clip((a * tau_l - b * tau_r) / det, -pull_max, push_max)
        f_r = _clip((a * tau_r - b * tau_l) / det, -pull_max, push_max)
    if not (np.abs(det) >= 1e-12).all():  # the scalar map's refusal, with its message
        wheel_torques_to_handle_forces(0.0, 0.0, people[int(np.argmin(np.abs(det)))]._walker)
    for person, sk in zip(people, s.tolist(), strict=True):
        person._s = sk
    return [
        HandleForces(left=(fl, 0.0), right=(fr, 0.0), down=person.params.lean_force)
        for person, fl, fr in zip(people, f_l.tolist(), f_r.tolist(), strict=True)
    ]


def _clip(x: np.ndarray, lo: Any, hi: Any) -> np.ndarray:
    """``min(max(x, lo), hi)`` of Python floats, element by element (NaN and signed zeros
    as Python's min and max leave them)."""
    low = np.where(lo > x, lo, x)
    return np.where(hi < low, hi, low)
