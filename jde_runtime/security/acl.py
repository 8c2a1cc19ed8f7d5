"""The router's access control: what each role may put, subscribe to, serve and ask.

One role per process kind, authenticated by Zenoh's user/password (the username *is* the
role). The router denies everything by default and allows, on ingress (from the client), only
what the table below grants; on egress (towards a client) it delivers whatever passed ingress
to whoever declared a matching subscriber or queryable, so the ingress grants alone decide who
writes, who reads and who answers. Roles:

* ``runtime``: the only one that drives (``jde/*/motors``), publishes state changes and
  commands schemas; it subscribes to the schemas' reports, motors and requests.
* ``sim``: the only one that publishes sensors, the clock and the map (and answers it).
* one role per schema (every schema a plugin registers, e.g. ``navigation``, or any other
  name a users file lists): only its own ``schema/<name>/...`` keys (it reads its goal
  requests and publishes its results), its stimuli, its liveliness token, its queryables;
  it reads sensors, states, stimuli and the map.
* ``operator``: activation requests on the operator key (the runtime checks that they speak for
  the operator, and that their target is a root), goal requests (``schema/*/goal``), the
  intruder's motors, status and tree queries; it reads everything.
* ``evaluator`` (:data:`SIM_CONTROL_ROLE`, used by ``jde-eval`` and ``jde up`` itself): the
  operator's rights plus the simulator's reset/configure query.
* ``observer``: subscribes and queries, nothing else.

The limits of the transport are here too: :data:`MAX_MESSAGE_BYTES` is sized for the largest
distance field supported (:data:`MAX_FIELD_CELLS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from jde_runtime.config.declarations import declaration
from jde_runtime.config.plugins import registered_schemas
from jde_runtime.wire.keys import Keys, check_name

RUNTIME, SIM, OPERATOR_ROLE, OBSERVER, SIM_CONTROL_ROLE = (
    "runtime", "sim", "operator", "observer", "evaluator")


def roles() -> tuple[str, ...]:
    """Every role ``jde secrets`` makes: the services and one per registered schema."""
    return (RUNTIME, SIM, *registered_schemas(), OPERATOR_ROLE, OBSERVER, SIM_CONTROL_ROLE)


MAX_FIELD_CELLS = 2048 * 2048
"""The largest grid supported: a 2048×2048 distance field (205 m square at 0.1 m)."""
MAX_MESSAGE_BYTES = 64 * 1024 * 1024
"""``transport/link/rx/max_message_size``: a GradientField (or the RunTrace holding one) of
:data:`MAX_FIELD_CELLS` cells carries two float32 grids (32 MiB) plus its route and samples;
twice that leaves room, and anything larger (a 200 MB flood) is dropped by the receiving link."""
assert 2 * (2 * 4 * MAX_FIELD_CELLS) <= MAX_MESSAGE_BYTES

ALL = "jde/**"


@dataclass(frozen=True)
class Grant:
    """Key expressions one role may use, per kind of message (ingress at the router)."""

    put: tuple[str, ...] = ()  # put and delete
    subscribe: tuple[str, ...] = ()  # declare_subscriber
    serve: tuple[str, ...] = ()  # declare_queryable and reply
    query: tuple[str, ...] = ()
    token: tuple[str, ...] = ()  # liveliness_token


def grant(role: str) -> Grant:
    """The grant of ``role``; any name that is not a service role is a schema role."""
    k = Keys.any_robot()
    # The tree on the common key and on the role's own lane (jde_runtime/transport/query_budget.py).
    tree = (k.runtime_tree, k.tree_of(check_name(role, "role"))) if role not in (
        RUNTIME, SIM) else ()
    readers = (*tree, k.map, k.any_schema("trace"), k.any_stimulus)
    # Each process reads the keys it uses, no others (jde_runtime/transport/dispatch.py keeps their
    # samples in arrival order); what each may WRITE stays its own.
    if role == RUNTIME:
        return Grant(
            put=(k.motors, k.any_state, k.any_schema("command"), k.any_schema("refused"),
                 k.any_schema("iterate"), k.step_grant),
            subscribe=(k.any_schema("report"), k.any_schema("motors"), k.any_schema("hello"),
                       k.any_schema("iterated"), k.any_runtime_request, k.clock),
            serve=(k.runtime_tree, f"{k.runtime_tree}/*"),
            query=(k.any_schema("describe"), k.any_schema("arbitrate"), k.sim_describe),
            token=(k.runtime_alive,))
    if role == SIM:
        return Grant(
            put=(k.laser, k.pose, k.clock, k.collision, k.sim_stats, k.intruder_pose),
            subscribe=(k.motors, k.intruder_motors, k.step_grant),
            serve=(k.map, k.sim_control, k.sim_describe, k.sim_resume),
            token=(k.sim_alive,))
    if role == OBSERVER:
        return Grant(subscribe=(ALL,), query=readers)
    if role in (OPERATOR_ROLE, SIM_CONTROL_ROLE):
        control = (k.sim_control, k.sim_resume) if role == SIM_CONTROL_ROLE else ()
        return Grant(put=(k.runtime_request, k.any_schema("goal"), k.intruder_motors),
                     subscribe=(ALL,),
                     query=readers + control)
    name = check_name(role, "schema role")
    declared = declaration(name)
    stimuli = tuple(k.stimulus(s) for s in (declared.stimuli if declared else ()))
    return Grant(
        put=(k.schema_report(name), k.schema_motors(name), k.schema_status(name),
             k.schema_result(name), k.schema_hello(name), k.schema_request(name),
             k.schema_iterated(name), *stimuli),
        subscribe=(k.schema_command(name), k.schema_refused(name), k.schema_iterate(name),
                   k.schema_goal(name),
                   k.any_state, k.clock, k.laser, k.pose, k.collision, k.intruder_pose,
                   k.any_stimulus, k.any_schema("status")),
        serve=(k.schema_describe(name), k.schema_arbitrate(name), k.schema_trace(name),
               *stimuli),
        query=(k.map, k.any_stimulus, *tree),
        token=(k.schema_alive(name),))


_MESSAGES = {
    "put": ("put", "delete"),
    "subscribe": ("declare_subscriber",),
    "serve": ("declare_queryable", "reply"),
    "query": ("query",),
    "token": ("liveliness_token",),
}


def access_control(roles: list[str] | tuple[str, ...]) -> dict[str, Any]:
    """The router's ``access_control`` section for these usernames (deny by default)."""
    rules: list[dict[str, Any]] = [
        {"id": "deliver", "permission": "allow", "flows": ["egress"],
         "messages": ["put", "delete", "declare_subscriber", "query", "reply",
                      "declare_queryable", "liveliness_token", "liveliness_query",
                      "declare_liveliness_subscriber"],
         "key_exprs": [ALL]},
        # Who is alive is no secret (health checks, jde-ctl status, the runtime's watch).
        {"id": "liveliness", "permission": "allow", "flows": ["ingress"],
         "messages": ["liveliness_query", "declare_liveliness_subscriber"],
         "key_exprs": [ALL]},
    ]
    subjects: list[dict[str, Any]] = [{"id": "everyone", "usernames": list(roles)}]
    policies: list[dict[str, Any]] = [{"id": "everyone", "rules": ["deliver", "liveliness"],
                                       "subjects": ["everyone"]}]
    for role in roles:
        granted = grant(role)
        ids = []
        for kind, messages in _MESSAGES.items():
            key_exprs = getattr(granted, kind)
            if key_exprs:
                ids.append(f"{role}/{kind}")
                rules.append({"id": ids[-1], "permission": "allow", "flows": ["ingress"],
                              "messages": list(messages), "key_exprs": list(key_exprs)})
        subjects.append({"id": role, "usernames": [role]})
        policies.append({"id": role, "rules": ids, "subjects": [role]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
