"""The page in headless Chromium survives restarts: the whole stack (its router included)
going away and coming back, and ``jde view`` itself being restarted."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from harness.processes import poll
from harness.stack import SCHEMAS
from tests.conftest import Processes, free_port, stop_processes
from tests.test_viewer_live import BROWSER_ARGS, chromium

WAIT_MS = 60_000


def start_stack(processes: Processes) -> list[subprocess.Popen[bytes]]:
    """The runtime hosting the router on the processes' endpoint, the simulator, the
    schemas."""
    started = [processes.start("runtime", "jde_runtime.transport.runtime_service"),
               processes.start("sim", "simulator.sim_service", "--map", "small", "--rate", "5")]
    started += [processes.start(name, "jde_runtime.transport.schema_cli", name, "--clock", "sim")
                for name in SCHEMAS]
    return started


@pytest.mark.slow
def test_the_page_comes_back_after_the_stack_and_the_view_restart(tmp_path: Path,
                                                                  robot: str) -> None:
    browser = chromium()
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed")
    processes = Processes(f"tcp/127.0.0.1:{free_port()}", robot, tmp_path)
    port = free_port()
    try:
        stack = start_stack(processes)
        view = processes.start("view", "viewer.web", "--port", str(port))
        poll(lambda: "serving http://" in processes.log("view"), 30.0, "the view serving")
        with sync_api.sync_playwright() as driver:
            context = driver.chromium.launch_persistent_context(
                str(tmp_path / "profile"), executable_path=browser, headless=True,
                args=BROWSER_ARGS)
            try:
                page = context.new_page()
                page.goto(f"http://127.0.0.1:{port}/")
                fresh = ("jdeView.mapLoaded && jdeView.treeRows >= 4 && "
                         "document.getElementById('silence').classList.contains('hidden')")
                page.wait_for_function(fresh, timeout=WAIT_MS)

                stop_processes(stack)  # router, simulator and schemas gone
                page.wait_for_function("!document.getElementById('silence').classList"
                                       ".contains('hidden')", timeout=WAIT_MS)
                assert "silent" in page.inner_text("#silence")
                stack = start_stack(processes)
                page.wait_for_function(fresh + " && jdeView.treeRows >= 4", timeout=WAIT_MS)
                frames = page.evaluate("jdeView.frames")

                processes.stop(view)
                page.wait_for_function("!jdeView.connected", timeout=WAIT_MS)
                view = processes.start("view", "viewer.web", "--port", str(port))
                page.wait_for_function(f"jdeView.connected && jdeView.frames > {frames} && "
                                       + fresh, timeout=WAIT_MS)
                assert page.inner_text("#conn") == "connected"
            finally:
                context.close()
    finally:
        processes.stop_all()
