"""The navigation behaviour as JDE schemas (paper, section 3): Navigation (root, actuation)
wakes Build-Gradient (perceptive: the distance field), then Follow-Gradient and VFF
(actuation siblings, VFF first when both are READY), and, beyond the paper, Obstacles
(perceptive: tracked movers, sensed cells), Give-Way and Recovery (actuation siblings; the
order of Navigation's ``priority``). Algorithms come from :mod:`navigation`; transport and
activation from :mod:`jde_runtime`."""

SCHEMAS = {
    "navigation": "schemas.navigation:Navigation",
    "build-gradient": "schemas.build_gradient:BuildGradient",
    "follow-gradient": "schemas.follow_gradient:FollowGradient",
    "vff": "schemas.vff:VFF",
    "obstacles": "schemas.obstacles:Obstacles",
    "give-way": "schemas.give_way:GiveWay",
    "recovery": "schemas.recovery:Recovery",
}
"""The navigation schemas, in the order a stack starts them (the one list: ``jde up``, the
in-process loop, the tests and the check of compose.yaml read it through the plugin registry)."""

PARAMS = "params.yaml"
"""Their parameters, keyed by node (units in the comments)."""

from schemas.navigation_declarations import DECLARATIONS as DECLARATIONS  # noqa: E402
from schemas.navigation_parameters import PARAMETERS as PARAMETERS  # noqa: E402

