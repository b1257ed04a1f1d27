"""A user's own brake guidance, outside the package: brake the side the walker should turn to.

Run it beside the built-in controllers:

    friwalk run paper-cooperative --set controller=examples/my_controller.py:make
    friwalk league --controllers paper,bangbang,examples/my_controller.py:make --seeds 3

``make(context)`` is called once per run; ``step(obs)`` once per 10 ms tick with what the
walker knows (docs/method.md, section 12). Parameters come from ``--set controller_params.gain=2``.
"""


class SteerByBraking:
    def __init__(self, gain: float) -> None:
        self.gain = gain  # brake level per radian of heading error towards the path [1/rad]

    def step(self, obs):
        # Head for the path: aim 1 rad of heading per metre of lateral error, at most 0.5 rad.
        aim = max(-0.5, min(0.5, -obs.l))
        error = obs.theta_tilde - aim  # > 0: heading too far left, brake the right wheel
        level = min(1.0, self.gain * abs(error))
        return (0.0, level) if error > 0 else (level, 0.0)


def make(context):
    params = dict(context.params)
    gain = float(params.pop("gain", 1.0))
    if params:  # a misspelt parameter would otherwise be ignored without a word
        raise ValueError(f"my_controller takes controller_params.gain only, got {sorted(params)}")
    return SteerByBraking(gain)
