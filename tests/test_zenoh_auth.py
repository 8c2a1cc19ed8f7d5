"""User/password authentication: a runtime hosting the router admits only known clients."""

from __future__ import annotations

import pytest
import zenoh

from jde_runtime.transport.zenoh_session import ZenohSettings, make_config, open_session
from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import TreeReply
from tests.conftest import Processes, free_port, wait_until


def test_hosted_router_checks_credentials(tmp_path, robot):
    users = tmp_path / "users.txt"
    users.write_text("operator:s3cret\nrobot:r0b0t\n")
    users.chmod(0o600)  # a users file others can read is refused (tests/test_security_files.py)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    processes = Processes(endpoint, robot, tmp_path)
    try:
        processes.start("runtime", "jde_runtime.transport.runtime_service",
                        env={"JDE_ZENOH_USERS": str(users)})
        good = ZenohSettings(router=endpoint, user="operator", password="s3cret")
        session = open_session(good, wait_s=15)
        try:
            keys = Keys(robot)

            def tree() -> TreeReply | None:
                for reply in session.get(keys.runtime_tree, timeout=1.0):
                    if reply.ok is not None:
                        return TreeReply.decode(reply.ok.payload.to_bytes())
                return None

            assert wait_until(tree, 10.0, what="the runtime's tree over an authenticated link")
        finally:
            session.close()
        for user, password in (("operator", "wrong"), (None, None)):
            with pytest.raises(zenoh.ZError):
                zenoh.open(make_config(ZenohSettings(router=endpoint, user=user,
                                                     password=password)))
    finally:
        processes.stop_all()
