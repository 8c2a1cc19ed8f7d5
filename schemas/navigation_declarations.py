"""What each navigation schema declares to the framework (jde_runtime.config.declarations):
whether the operator may wake it (only Navigation, the root) and the stimuli it publishes (the
ACL lets only their owner publish them). What a parent may modulate, and within which range,
is declared with the parameters themselves (schemas/navigation_parameters.py, ``modulated=True``).
"""

from __future__ import annotations

from jde_runtime.config.declarations import Declaration

DECLARATIONS: dict[str, Declaration] = {
    "navigation": Declaration(operator_root=True),
    "build-gradient": Declaration(stimuli=("gradient",)),
    "follow-gradient": Declaration(),
    "vff": Declaration(),
    "obstacles": Declaration(stimuli=("movers", "sensed")),
    "give-way": Declaration(),
    "recovery": Declaration(),
}
