"""The router's limits below the ACL: a size per key.

The link's ``max_message_size`` (:data:`jde_runtime.security.acl.MAX_MESSAGE_BYTES`, 64 MiB) is
sized
for the largest distance field, and it was the only bound: a reader's 60 MB puts on a key the
runtime reads grew the runtime from 172 to 238 MiB for good, and 13.6-16.9 k tree queries in
5 s from one observer left it unresponsive for 10-30 s. So the router hosting the stack also
drops (Zenoh's ``low_pass_filter``, on ingress) any message above its key's size: a motor
command, a report, a request, a state change or a clock is a few hundred bytes (their types
refuse more than 64 KiB anyway); a scan at most 512 KiB; only fields, traces, the map and the
tree are big.

Query floods are the runtime's to absorb (jde_runtime/transport/tree.py: one reply built per batch
of
waiting queries, at most 50 a second). Zenoh's ``downsampling`` of queries is no rate limit a
client can live with: it drops any query sooner than 1/rate after the previous one on that
link, so a schema's owner-table refresh followed at once by its own tree query lost the second.
"""

from __future__ import annotations

from typing import Any

from jde_runtime.wire.keys import Keys

MARGIN = 4 * 1024  # bytes: the attachment and the encoding's own overhead
CONTROL_BYTES = 64 * 1024 + MARGIN  # wire.Message.MAX_BYTES: commands, reports, requests
SENSOR_BYTES = 1024 * 1024 + MARGIN  # a LaserScan (512 KiB), movers, a description, a status
_MESSAGES = ["put", "delete", "query", "reply"]


def size_limits(k: Keys) -> list[dict[str, Any]]:
    """The ``low_pass_filter`` section: every small key with its size (bytes)."""
    control = [k.motors, k.intruder_motors, k.any_state, k.any_runtime_request, k.clock,
               k.pose, k.collision, k.step_grant,
               *(k.any_schema(kind) for kind in ("report", "motors", "hello", "iterated",
                                                 "command", "refused", "iterate",
                                                 "arbitrate", "goal", "result"))]
    sensors = [k.laser, k.movers, k.intruder_pose, k.sim_stats, k.sim_control, k.sim_resume,
               k.sim_describe, k.any_schema("describe"), k.any_schema("status")]
    return [{"id": "control", "flows": ["ingress"], "messages": _MESSAGES,
             "key_exprs": control, "size_limit": CONTROL_BYTES},
            {"id": "sensors", "flows": ["ingress"], "messages": _MESSAGES,
             "key_exprs": sensors, "size_limit": SENSOR_BYTES}]

