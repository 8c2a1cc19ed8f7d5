"""Ownership that heals, on a real ``jde up --secrets`` stack: an attacker holding VFF's
password holds VFF's liveliness token and answers VFF's describe query when the real VFF is
killed, without a voucher or with a copy of the first VFF's. The restart the supervisor makes
(vouched for by a token of its own launch: jde_runtime/security/vouching.py) takes the name back and
the attacker is refused; the dead VFF is released when its process ends; the supervisor never
gives up on a refused name."""

from __future__ import annotations

import dataclasses
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from bringup.composition import SCHEMAS
from bringup.viewing import record_run
from harness.up_process import Up, alive
from jde_runtime.security.credentials import create, role_environment
from jde_runtime.security.identity import SchemaHello, SchemaRefusal
from jde_runtime.security.vouching import EXIT_REFUSED
from jde_runtime.transport.zenoh_session import ZenohSettings, open_session
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import SchemaDescription, StateChange
from operator_tools import client
from supervisor.supervision import GIVE_UP_DEATHS, ProcessSpec, Supervisor
from tests.conftest import wait_until
from tests.secure_stack import SecureStack


@pytest.fixture
def up(tmp_path, robot, request) -> Iterator[tuple[Up, dict[str, ZenohSettings]]]:
    secrets = tmp_path / "secrets"
    create(secrets)
    stack = Up(tmp_path, robot, "--secrets", str(secrets), map_name="small", rate=2.0,
               env=getattr(request, "param", None))
    roles = {}
    for role in ("vff", "observer", "runtime"):
        env = role_environment(secrets, role)
        roles[role] = ZenohSettings(router=stack.router, robot=robot,
                                    user=env["JDE_ZENOH_USER"],
                                    password=env["JDE_ZENOH_PASSWORD"])
    try:
        stack.wait_ready()
        yield stack, roles
    finally:
        stack.kill_everything()


def vff_owner_pid(session: zenoh.Session, keys: Keys) -> int:
    reply = client.query_one(session, keys.runtime_tree, client.TreeReply, timeout=1.0)
    info = next((s for s in reply.schemas if s.name == "vff"), None) if reply else None
    return info.pid if info is not None and info.alive else 0


def impersonate(attacker: zenoh.Session, keys: Keys, forged: SchemaDescription,
                ) -> tuple[list[SchemaRefusal], zenoh.LivelinessToken]:
    """The attacker answers VFF's describe query with ``forged`` and holds VFF's token; the
    refusals the runtime sends it are collected."""
    refusals: list[SchemaRefusal] = []
    attacker.declare_subscriber(keys.schema_refused("vff"), lambda s: refusals.append(
        SchemaRefusal.decode(s.payload.to_bytes())))
    raw = forged.encode()
    attacker.declare_queryable(keys.schema_describe("vff"),
                               lambda query: query.reply(keys.schema_describe("vff"), raw))
    token = attacker.liveliness().declare_token(keys.schema_alive("vff"))
    time.sleep(0.5)
    return refusals, token


@pytest.mark.slow
def test_an_impostor_holding_the_token_never_locks_a_restarted_vff_out(up):
    stack, roles = up
    keys = Keys(stack.robot)
    with open_session(roles["observer"], wait_s=30) as observer, \
            open_session(roles["vff"], wait_s=30) as attacker:
        first = stack.pids()["vff"]
        wait_until(lambda: vff_owner_pid(observer, keys) == first, 30, interval=0.2,
                   what="the first VFF owning its name (positive control)")
        refusals, token = impersonate(attacker, keys, SchemaDescription(
            name="vff", kind="actuation", period=0.1, pid=4242, host="attacker",
            instance="attacker", nonce="f" * 32, zid=str(attacker.zid()), started=1.0))
        os.kill(first, signal.SIGKILL)  # the token stays: the attacker holds one too
        restarted = stack.wait_restart("vff", 1)
        assert restarted != first and alive(restarted)
        wait_until(lambda: vff_owner_pid(observer, keys) == restarted, 30, interval=0.2,
                   what=f"the restarted VFF (pid {restarted}) owning its name; runtime says: "
                        f"{stack.stdout()[-3000:]}")
        wait_until(lambda: any(r.instance == "attacker" for r in refusals), 10, interval=0.1,
                   what="the attacker refused as an impostor")
        time.sleep(3.0)  # the name stays with it while the attacker goes on
        assert vff_owner_pid(observer, keys) == restarted and alive(restarted)
        token.undeclare()
    out = stack.stdout() + stack.stderr()
    assert "GAVE UP" not in out and "GIVING UP" not in out, out[-3000:]


def first_description(session: zenoh.Session, keys: Keys, pid: int) -> SchemaDescription:
    """What VFF (pid ``pid``) tells the runtime: the attacker's copy of its voucher."""
    for _ in range(20):
        for reply in session.get(keys.schema_describe("vff"), timeout=1.0):
            if reply.ok is not None:
                description = SchemaDescription.decode(reply.ok.payload.to_bytes())
                if description.pid == pid:
                    return description
    raise AssertionError("VFF never described itself")


@pytest.mark.slow
@pytest.mark.parametrize("up", [{"JDE_ZYGOTE": "0"}], indirect=True)  # a restart takes seconds
def test_a_copy_of_the_dead_vffs_voucher_vouches_for_nobody(up):
    """The attacker answers VFF's describe query with the first VFF's own voucher (a copy, as
    from its environment or its description) and an earlier start time, and holds its token.
    The dead VFF is released before its restart even says hello (the supervisor saw it end),
    and the restart owns the name: a voucher is its launch's, once."""
    stack, roles = up
    keys = Keys(stack.robot)
    with open_session(roles["observer"], wait_s=30) as observer, \
            open_session(roles["runtime"], wait_s=30) as thief, \
            open_session(roles["vff"], wait_s=30) as attacker:
        first = stack.pids()["vff"]
        wait_until(lambda: vff_owner_pid(observer, keys) == first, 30, interval=0.2,
                   what="the first VFF owning its name (positive control)")
        stolen = first_description(thief, keys, first)
        assert stolen.voucher, "the supervisor vouched for nobody"
        events: list[tuple[str, int]] = []  # ("dead", 0) from the runtime, ("hello", pid)
        observer.declare_subscriber(keys.state("vff"), lambda s: events.append(
            ("dead", 0)) if StateChange.decode(s.payload.to_bytes()).reason == "dead" else None)
        observer.declare_subscriber(keys.schema_hello("vff"), lambda s: events.append(
            ("hello", SchemaHello.decode(s.payload.to_bytes()).pid)))
        refusals, token = impersonate(attacker, keys, dataclasses.replace(
            stolen, pid=4242, host="attacker", instance="attacker", zid=str(attacker.zid()),
            started=1.0))
        os.kill(first, signal.SIGKILL)  # the token stays: the attacker holds one too
        restarted = stack.wait_restart("vff", 1)
        wait_until(lambda: vff_owner_pid(observer, keys) == restarted, 30, interval=0.2,
                   what=f"the restarted VFF (pid {restarted}) owning its name; runtime says: "
                        f"{stack.stdout()[-3000:]}")
        wait_until(lambda: any(r.instance == "attacker" for r in refusals), 10, interval=0.1,
                   what="the attacker refused as an impostor")
        assert ("dead", 0) in events and ("hello", restarted) in events, events
        assert events.index(("dead", 0)) < events.index(("hello", restarted)), (
            f"the dead VFF was released only when its restart came: {events}")
        time.sleep(3.0)  # the name stays with it while the attacker goes on
        assert vff_owner_pid(observer, keys) == restarted and alive(restarted)
        token.undeclare()
    out = stack.stdout() + stack.stderr()
    assert "GAVE UP" not in out and "GIVING UP" not in out, out[-3000:]


def test_the_supervisor_never_gives_up_on_a_name_an_impostor_holds(tmp_path, capsys):
    """Positive control in the same supervisor: a child that fails on its own is given up."""
    (tmp_path / "refused.py").write_text(f"import sys\nsys.exit({EXIT_REFUSED})\n")
    (tmp_path / "broken.py").write_text("import sys\nsys.exit(1)\n")
    output = open(tmp_path / "out.txt", "w")  # noqa: SIM115 - closed below
    specs = [ProcessSpec(name, name, refused_code=EXIT_REFUSED) for name in ("refused", "broken")]
    supervisor = Supervisor(specs,
                            output=output, log_dir=tmp_path / "logs", cwd=tmp_path,
                            env=dict(os.environ, PYTHONPATH=str(tmp_path)))
    supervisor.start()
    try:
        wait_until(lambda: supervisor.supervise() is not None and "broken" in supervisor.gave_up,
                   60, interval=0.05, what="the supervisor giving up on the broken child")
        assert supervisor.restarts["refused"] >= GIVE_UP_DEATHS - 1  # refused as often...
        wait_until(lambda: supervisor.supervise() is not None
                   and supervisor.restarts["refused"] > GIVE_UP_DEATHS, 30, interval=0.05,
                   what="the refused child restarted past the give-up count")  # ...and on
        assert "refused" not in supervisor.gave_up
    finally:
        supervisor.stop()
        output.close()
    said = (tmp_path / "out.txt").read_text() + capsys.readouterr().err
    assert "refused was refused by the runtime" in said and "impostor" in said, said


@pytest.mark.slow
def test_no_child_of_a_secure_stack_holds_a_password_in_its_environment(tmp_path, robot):
    """Spawned children (JDE_ZYGOTE=0: each its own exec, its environment in /proc) get the
    path of their role's 0600 file, never the password, and a schema the path of its
    launch's token file, never the token; the stack coming up is the positive
    control (every child authenticated with it). SPT_NOENV keeps setproctitle from writing
    the title over the environment's memory, so /proc shows what the child was given."""
    secrets = tmp_path / "secrets"
    create(secrets)
    passwords = {role: role_environment(secrets, role)["JDE_ZENOH_PASSWORD"]
                 for role in ("runtime", "sim", "vff", "navigation", "operator")}
    # The shell that starts it holds the operator's password (`set -a; . operator.env`).
    operator = role_environment(secrets, "operator")
    stack = Up(tmp_path, robot, "--secrets", str(secrets), map_name="small", rate=2.0,
               env={"JDE_ZYGOTE": "0", "SPT_NOENV": "1", **operator})
    try:
        pids = stack.wait_ready()
        assert {"runtime", "sim", "vff", "navigation"} <= set(pids)
        for name, pid in pids.items():
            environ = Path(f"/proc/{pid}/environ").read_bytes().decode(errors="replace")
            values = dict(item.split("=", 1) for item in environ.split("\0") if "=" in item)
            assert not values.get("JDE_ZENOH_PASSWORD"), name
            assert not [role for role, word in passwords.items() if word in environ], name
            assert "JDE_ZENOH_CREDENTIALS=" in environ, name
            # A schema's voucher too: the path of its launch's token file, not the token.
            assert "JDE_VOUCHER=" not in environ, name
            assert ("JDE_VOUCHER_FILE=" in environ) == (name in SCHEMAS), name
    finally:
        stack.kill_everything()


def recorder_pids() -> list[int]:
    """This test's ``jde record`` children."""
    found = []
    for stat_file in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat_file.read_text().rsplit(")", 1)[1].split()[1])
            command = (stat_file.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if parent == os.getpid() and b"viewer.record" in command:
            found.append(int(stat_file.parent.name))
    return found


def test_jde_evals_recorder_logs_in_without_a_password_in_its_environment(tmp_path):
    """The recorder of a secure ``jde-eval --record`` run (viewing.record_run) is handed the
    evaluator's password by a 0600 file; its recording starting on the authenticated router is
    the positive control (a wrong or missing password is refused there)."""
    stack = SecureStack(tmp_path)
    try:
        stack.start_runtime()
        settings = stack.settings("evaluator")
        stack.session("observer")  # the router is up
        with record_run(settings, tmp_path, "run", lambda: None):
            pids = recorder_pids()
            assert len(pids) == 1
            environ = Path(f"/proc/{pids[0]}/environ").read_bytes()
            assert settings.password.encode() not in environ
            assert b"JDE_ZENOH_PASSWORD" not in environ and b"JDE_ZENOH_CREDENTIALS=" in environ
        assert (tmp_path / "run.mcap").stat().st_size > 0
        assert not recorder_pids()
    finally:
        stack.close()
