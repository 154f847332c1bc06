"""app.localserver: a start that does not get ready says why (the test servers' failures in
CI show only what this error carries)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from app.localserver import LocalServer, process_report


def test_process_report_lists_the_group_with_its_cpu_time() -> None:
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import time\nprint('up', flush=True)\nwhile True: time.sleep(0.05)",
        ],
        start_new_session=True,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        # Reported once it runs its loop: a child still loading Python was seen in state D
        # (waiting on the disk) on a busy machine. Any state of a live process will do.
        assert child.stdout is not None and child.stdout.readline() == "up\n"
        lines = process_report(child.pid).splitlines()
        assert len(lines) == 1
        pid, state, cpu_s, rss_mb, cmd = lines[0].split(" ", 4)
        assert int(pid) == child.pid and state in "RSD"
        assert 0.0 <= float(cpu_s) < 5.0 and 1 <= int(rss_mb) < 200
        assert cmd.startswith(sys.executable)
    finally:
        child.kill()
        child.wait()
    assert process_report(child.pid) == "(none)"


@pytest.mark.skipif(
    __import__("planner.optimisation.kernels", fromlist=["x"]).compiler() is None,
    reason="no C compiler: a worker does not wait for a cache it cannot fill",
)
def test_a_server_not_ready_in_time_reports_its_state(tmp_path) -> None:
    """/readyz is 503 while the worker warms up; past the timeout the error gives that
    answer, the server's processes (the warming worker among them) and its log. The worker
    is held in its warm-up, deterministically: its cache of compiled node functions is
    empty and another process (this test) holds the lock of the one filling it."""
    from planner.cache import locked
    from planner.optimisation.kernels import entry_for

    entry = entry_for(tmp_path)
    env = {"STEPOVER_WORKERS": "1", "STEPOVER_CACHE_DIR": str(tmp_path)}
    server = LocalServer(env, timeout_s=4.0)
    with locked(tmp_path, entry.payload.name), pytest.raises(TimeoutError) as err:
        server.__enter__()
    text = str(err.value)
    assert "not ready after 4.0 s; last /readyz: " in text
    report = text.split("processes (pid state cpu_s rss_mb cmd):\n", 1)[1].split("\nlog:\n")[0]
    assert any("app.cli serve" in line for line in report.splitlines())
    assert server.proc is None  # stopped
    assert os.path.exists(server.log_path)
    server.cleanup()
