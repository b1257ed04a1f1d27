"""A person of your own, outside the package: aims at a point ahead on the path, holds a pace.

Run it with any controller, in sweeps and leagues:

    friwalk run paper-cooperative --set person.kind=examples/my_person.py:make
    friwalk sweep paper-cooperative --set person.kind=examples/my_person.py:make \\
        --grid person.params.lookahead=0.5,2.0 --seeds 3 --workers 2

``make(context)`` is called once per run; ``step(truth)`` once per control period with the
walker's true state (a person sees and feels the walker). Its pace is the scenario's
``person.gains.v_d``; its own parameters come from ``--set person.params.lookahead=1.5``.
"""

import math

from friwalk_mj.controllers.angles import wrap_angle
from friwalk_mj.plant import HandleForces


class Pursuer:
    def __init__(self, context, lookahead: float, steer: float) -> None:
        self.path, self.walker, self.person = context.path, context.walker, context.person
        self.lookahead = lookahead  # how far ahead on the path it aims [m]
        self.steer = steer  # push difference per radian of heading error [N/rad]
        self.s = context.s0

    def step(self, truth):
        pose, walker, person = truth.pose, self.walker, self.person
        v_d = person.gains.v_d
        # The push that rolls the walker at v_d against its wheels' damping (b_w v / r^2 per
        # wheel), plus 20 N per m/s of speed short of it.
        forward = walker.b_w * v_d / walker.r**2 + 20.0 * (v_d - truth.v)
        self.s = self.path.project(pose.x, pose.y, self.s)
        tx, ty = self.path.point(min(self.s + self.lookahead, self.path.length))
        error = wrap_angle(math.atan2(ty - pose.y, tx - pose.x) - pose.theta)
        turn = self.steer * error  # > 0: turn left, push the right handle harder

        def clip(force):
            return min(max(force, -person.pull_max), person.push_max)

        return HandleForces(
            left=(clip(forward - turn), 0.0), right=(clip(forward + turn), 0.0), down=0.0
        )


def make(context):
    params = dict(context.params)
    lookahead = float(params.pop("lookahead", 1.0))
    steer = float(params.pop("steer", 10.0))
    if params:  # a misspelt parameter would otherwise be ignored without a word
        raise ValueError(f"my_person takes person.params lookahead and steer, got {sorted(params)}")
    if not lookahead > 0.0:
        raise ValueError(f"person.params.lookahead must be > 0 m, got {lookahead}")
    return Pursuer(context, lookahead, steer)
