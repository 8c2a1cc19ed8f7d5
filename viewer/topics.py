"""Which message type travels on which key of a robot, and how a recording names things.

A recording (MCAP) holds one raw channel per Zenoh key, topic = the key itself, message
encoding ``msgpack`` (the exact bytes that travelled), plus two kinds of pseudo-topics that no
key can be mistaken for, since Zenoh keys never contain ``#``:

- ``KEY#reply``: a reply to a query on KEY (the runtime's tree, the map, Navigation's trace,
  a stimulus), so a replay can answer the same queries;
- ``KEY#alive``: a liveliness token appearing (``{"alive": true}``) or going
  (``{"alive": false}``), msgpack too.

Foxglove's channels (topics starting with ``/``) sit beside them in the same file.
"""

from __future__ import annotations

from jde_runtime.wire.codec import Message
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import (
    ActivationRequest,
    Clock,
    IterationReport,
    MotorCommand,
    SchemaCommand,
    StateChange,
    TreeReply,
)
from robot_interface.messages import Collision, LaserScan, OccupancyGrid, Pose
from schemas.navigation_messages import GradientField, NavigationStatus, RunTrace
from simulator.sim_messages import MoverStates, SimStats

REPLY = "#reply"
ALIVE = "#alive"
RAW_ENCODING = "msgpack"
NAVIGATION = "navigation"


def message_type(keys: Keys, key: str) -> type[Message] | None:
    """The message type published on (or replied for) ``key``; None when it is not known."""
    fixed: dict[str, type[Message]] = {
        keys.laser: LaserScan, keys.pose: Pose, keys.intruder_pose: Pose, keys.clock: Clock,
        keys.collision: Collision, keys.movers: MoverStates, keys.sim_stats: SimStats,
        keys.motors: MotorCommand, keys.intruder_motors: MotorCommand,
        keys.runtime_request: ActivationRequest, keys.runtime_tree: TreeReply,
        keys.map: OccupancyGrid, keys.stimulus("gradient"): GradientField,
    }
    if key in fixed:
        return fixed[key]
    if key.startswith(f"{keys.prefix}/state/"):
        return StateChange
    schema = keys.schema_of(key)
    if schema is None:
        return None
    per_schema: dict[str, type[Message]] = {
        keys.schema_report(schema): IterationReport,
        keys.schema_motors(schema): MotorCommand,
        keys.schema_command(schema): SchemaCommand,
    }
    if schema == NAVIGATION:
        per_schema[keys.schema_status(schema)] = NavigationStatus
        per_schema[keys.schema_trace(schema)] = RunTrace
    return per_schema.get(key)


def live_keys(keys: Keys) -> list[str]:
    """What a viewer subscribes to (not the motor and command traffic it does not show)."""
    return [keys.pose, keys.laser, keys.clock, keys.intruder_pose, keys.movers,
            keys.sim_stats, keys.collision, keys.any_state, keys.any_schema_report,
            keys.schema_status(NAVIGATION), f"{keys.prefix}/stimulus/*"]


def rebase(key: str, source: Keys, target: Keys) -> str:
    """``key`` of robot ``source`` as the same key of robot ``target`` (replay under another
    name)."""
    if key == source.prefix or key.startswith(source.prefix + "/"):
        return target.prefix + key[len(source.prefix):]
    return key
