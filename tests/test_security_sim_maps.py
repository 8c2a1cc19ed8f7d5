"""The simulator opens maps only from the shipped ones, its --map's and --scenario's
directories and its --maps directories: an evaluator's reset naming any other file of the host
(the shadow password file, a valid map elsewhere, an allowed map whose image is elsewhere) is
refused before the file is looked at, with one error for all of them that names no host path.
A real secure stack (runtime hosting the router with the ACL, the simulator under its role),
attacked with the evaluator's credentials (the only role that may reset)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from jde_runtime.wire.keys import Keys
from maps import MAPS_DIR
from simulator.engine import SimConfig, Simulation
from simulator.map_dirs import allowed_map_dirs
from simulator.sim_messages import SimReply, SimReset
from simulator.sim_service import build_parser
from tests.conftest import wait_until
from tests.secure_stack import SecureStack

SHADOW = "/etc/shadow"


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[SecureStack, Path, Path]]:
    root = tmp_path_factory.mktemp("secure-maps")
    allowed, elsewhere = root / "allowed", root / "elsewhere"
    for directory in (allowed, elsewhere):
        directory.mkdir()
        shutil.copy(MAPS_DIR / "small.pgm", directory / "copy.pgm")
        (directory / "copy.yaml").write_text((MAPS_DIR / "small.yaml").read_text().replace(
            "image: small.pgm", "image: copy.pgm"))
    # An allowed description whose image lies outside the allowed directories.
    (allowed / "escape.yaml").write_text((MAPS_DIR / "small.yaml").read_text().replace(
        "image: small.pgm", f"image: {elsewhere / 'copy.pgm'}"))
    secure = SecureStack(root)
    try:
        secure.start_runtime()
        # The directory of --map is allowed (--maps DIR adds more: the unit test below).
        secure.start("sim", "simulator.sim_service", "--map", str(allowed / "copy.yaml"),
                     "--rate", "5", role="sim")
        yield secure, allowed, elsewhere
    finally:
        secure.close()


def answer(session: zenoh.Session, stack: SecureStack, map_name: str,
           known_map: str = "") -> SimReply | None:
    request = SimReset(map=map_name, pose=[1.5, 1.5, 0.0], known_map=known_map).encode()
    for reply in session.get(stack.keys.sim_control, payload=request, timeout=5.0):
        if reply.ok is not None:
            return SimReply.decode(reply.ok.payload.to_bytes())
    return None


def reset(session: zenoh.Session, stack: SecureStack, map_name: str) -> SimReply:
    reply = answer(session, stack, map_name)
    assert reply is not None, f"no reply to the reset naming {map_name}"
    return reply


def test_a_reset_opens_no_map_outside_the_allowed_directories(stack):
    secure, allowed, elsewhere = stack
    evaluator = secure.session("evaluator")
    wait_until(lambda: (r := answer(evaluator, secure, "small")) and r.ok, 60, interval=0.5,
               what="the simulator answering the evaluator")
    # Positive control: the shipped maps and the maps of --map's directory load.
    assert reset(evaluator, secure, "office").ok
    assert reset(evaluator, secure, str(allowed / "copy.yaml")).ok
    refused = {name: reset(evaluator, secure, name) for name in (
        SHADOW, "/no/such/file.yaml", str(elsewhere / "copy.yaml"),
        str(allowed / ".." / "elsewhere" / "copy.yaml"), str(allowed / "escape.yaml"))}
    for name, reply in refused.items():
        assert not reply.ok, f"{name} was loaded"
        # Nothing of the host outside the allowed directories shows in the error.
        assert str(elsewhere) not in reply.error.replace(name, ""), reply.error
        assert "Permission" not in reply.error and "parse" not in reply.error, reply.error
    # The shadow file and a path that does not exist get the same answer: whether a file
    # exists (or parses) outside the allowed directories is not told.
    assert (refused[SHADOW].error.replace(SHADOW, "X")
            == refused["/no/such/file.yaml"].error.replace("/no/such/file.yaml", "X"))
    assert "image" in refused[str(allowed / "escape.yaml")].error
    # The planner's map of a reset (known_map) is opened under the same rule.
    assert answer(evaluator, secure, "small", known_map=str(allowed / "copy.yaml")).ok
    shadow_known = answer(evaluator, secure, "small", known_map=SHADOW)
    assert shadow_known is not None and not shadow_known.ok
    assert (shadow_known.error.replace(SHADOW, "X")
            == refused["/no/such/file.yaml"].error.replace("/no/such/file.yaml", "X"))
    assert reset(evaluator, secure, "small").ok  # and the simulator goes on


def test_maps_dirs_come_from_the_command_line_only(tmp_path):
    extra = tmp_path / "extra"
    extra.mkdir()
    scenario = tmp_path / "runs" / "set.yaml"
    scenario.parent.mkdir()
    scenario.write_text("scenarios:\n  - {name: a, map: office, start: [2, 12.25, 0], "
                        "goal: [26, 12.25], timeout_s: 60}\n")
    args = build_parser().parse_args(["--scenario", str(scenario), "--maps", str(extra)])
    dirs = allowed_map_dirs(args)
    assert dirs[0] == MAPS_DIR and extra.resolve() in dirs and scenario.parent.resolve() in dirs
    simulation = Simulation(SimConfig(), Keys("t"), lambda key, message: None, dirs)
    (extra / "copy.pgm").write_bytes((MAPS_DIR / "small.pgm").read_bytes())
    (extra / "copy.yaml").write_text((MAPS_DIR / "small.yaml").read_text().replace(
        "image: small.pgm", "image: copy.pgm"))
    assert simulation.configure(SimReset(map=str(extra / "copy.yaml"))).ok
    refused = simulation.configure(SimReset(map=str(tmp_path / "copy.yaml")))
    assert not refused.ok and "not among the allowed maps" in refused.error
