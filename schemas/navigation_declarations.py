"""What each navigation schema declares to the framework (jde_runtime.config.declarations): the
parameters its parent may modulate, with their ranges; whether the operator may wake it (only
Navigation, the root); the stimuli it publishes (the ACL lets only their owner publish them).

Everything else in ``schemas/params.yaml`` (safety rectangles, gains, speeds) is fixed at
start and refused as modulation, by the runtime and by the schema's own host.
"""

from __future__ import annotations

from jde_runtime.config.declarations import Declaration

GOAL_SPAN = 1.0e6  # m: goals within ±1000 km of the map origin
MAX_GOAL_ID = 1e12  # goal ids (ms since 2024 plus a counter) within the wire's float bound
_GOAL = {"goal_x": (-GOAL_SPAN, GOAL_SPAN), "goal_y": (-GOAL_SPAN, GOAL_SPAN),
         "goal_id": (0.0, MAX_GOAL_ID)}

DECLARATIONS: dict[str, Declaration] = {
    "navigation": Declaration({**_GOAL, "goal_timeout_s": (1.0, 86_400.0),
                               "stuck_timeout_s": (1.0, 3_600.0)}, operator_root=True),
    "build-gradient": Declaration(dict(_GOAL), stimuli=("gradient",)),
    "follow-gradient": Declaration({"goal_id": _GOAL["goal_id"]}),
    "vff": Declaration({"goal_id": _GOAL["goal_id"]}),
    "obstacles": Declaration({"goal_id": _GOAL["goal_id"]}, stimuli=("movers", "sensed")),
    "give-way": Declaration({"goal_id": _GOAL["goal_id"]}),
    "recovery": Declaration({"goal_id": _GOAL["goal_id"]}),
}
