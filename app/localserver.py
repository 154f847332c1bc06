"""Run the real service as a subprocess on a free 127.0.0.1 port (tests and benchmarks).

``LocalServer`` starts ``stepover serve`` (or any given command line), waits until /healthz
(and optionally /readyz) answers, and stops the process group on exit. It binds 127.0.0.1
only and is not used by the service itself.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType

import httpx


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def serve_command(port: int, workers: int | None = None) -> list[str]:
    cmd = [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port)]
    if workers is not None:
        cmd += ["--workers", str(workers)]
    return [*cmd, "--log-level", "warning"]


def _proc_stat(d: Path) -> tuple[list[str], str]:
    """/proc/<pid>/stat's fields after the command, and the command line (spaces for NULs)."""
    stat = (d / "stat").read_text()
    cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    return stat.rsplit(")", 1)[1].split(), cmd


def spawned_workers(ppid: int) -> list[int]:
    """The live pool workers (multiprocessing's spawned children, not its resource tracker)
    of process ``ppid``, read from /proc (Linux)."""
    out = []
    for d in Path("/proc").glob("[0-9]*"):
        try:
            fields, cmd = _proc_stat(d)
        except OSError:  # ended meanwhile
            continue
        # fields[0] is the state: a zombie has ended, only its parent has not reaped it
        if int(fields[1]) == ppid and "spawn_main" in cmd and fields[0] != "Z":
            out.append(int(d.name))
    return sorted(out)


def workers_left(ppid: int, timeout_s: float) -> list[int]:
    """The pool workers of ``ppid`` still alive after waiting up to ``timeout_s`` for none."""
    end = time.monotonic() + timeout_s
    while (left := spawned_workers(ppid)) and time.monotonic() < end:
        time.sleep(0.05)
    return left


def process_report(pgid: int) -> str:
    """One line per live process of process group ``pgid``, read from /proc (Linux)."""
    tick, page = os.sysconf("SC_CLK_TCK"), os.sysconf("SC_PAGE_SIZE")
    lines = []
    for d in sorted(Path("/proc").glob("[0-9]*"), key=lambda d: int(d.name)):
        try:
            fields, cmd = _proc_stat(d)
        except OSError:
            continue
        # After the command: state ppid pgrp ... utime (12th) stime (13th) ... rss (22nd).
        if int(fields[2]) != pgid:
            continue
        cpu_s = (int(fields[11]) + int(fields[12])) / tick
        rss_mb = int(fields[21]) * page / 2**20
        lines.append(f"{d.name} {fields[0]} {cpu_s:.1f} {rss_mb:.0f} {' '.join(cmd.split())[:120]}")
    return "\n".join(lines) or "(none)"


class LocalServer:
    """A service subprocess; use as a context manager."""

    def __init__(
        self,
        env: Mapping[str, str] | None = None,
        *,
        command: Sequence[str] | None = None,
        port: int | None = None,
        workers: int | None = None,
        wait_ready: bool = True,
        timeout_s: float = 240.0,
        cwd: str | None = None,
    ) -> None:
        self.port = port or free_port()
        self.command = list(command) if command is not None else serve_command(self.port, workers)
        self.env = {**os.environ, **(env or {})}
        self.wait_ready = wait_ready
        self.timeout_s = timeout_s
        self.cwd = cwd
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen[bytes] | None = None
        # A file, not a pipe: nobody reads a pipe while the server runs, and a full pipe
        # would block the server's logging.
        fd, self.log_path = tempfile.mkstemp(prefix="stepover-server-", suffix=".log")
        self._log = os.fdopen(fd, "wb")

    def __enter__(self) -> LocalServer:
        self.proc = subprocess.Popen(
            self.command,
            env=self.env,
            cwd=self.cwd,
            stdout=subprocess.DEVNULL,
            stderr=self._log,
            start_new_session=True,  # its own process group: stopping it stops the workers
        )
        try:
            self._wait()
        except BaseException:
            self.stop()
            raise
        return self

    def _wait(self) -> None:
        assert self.proc is not None
        deadline = time.monotonic() + self.timeout_s
        path = "/readyz" if self.wait_ready else "/healthz"
        last = "no answer yet"
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"server exited with {self.proc.returncode}:\n{self.log()[-4000:]}"
                )
            try:
                r = httpx.get(self.url + path, timeout=2.0)
                if r.status_code == 200:
                    return
                last = f"{r.status_code} {r.text[:500]}"
            except httpx.HTTPError as e:
                last = repr(e)
            time.sleep(0.1)
        # Everything that tells a hung start from a slow one: the last answer, what each
        # process of the server's group has done, and the server's own log.
        raise TimeoutError(
            f"server on {self.url} not ready after {self.timeout_s} s; last {path}: {last}\n"
            f"load average {os.getloadavg()}; processes (pid state cpu_s rss_mb cmd):\n"
            f"{process_report(self.proc.pid)}\n"
            f"log:\n{self.log()[-4000:]}"
        )

    def log(self) -> str:
        """What the server wrote to stderr so far."""
        # Read through a new file object: seeking the shared descriptor would move the
        # server's write position too.
        with open(self.log_path, "rb") as f:
            return f.read().decode(errors="replace")

    def stop(self) -> None:
        proc, self.proc = self.proc, None
        if proc is not None:
            if proc.poll() is None:
                # SIGTERM to the server alone: uvicorn shuts down gracefully and its lifespan
                # stops the pool. Whatever of its process group is left after that is killed.
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if not self._log.closed:
            self._log.close()

    def cleanup(self) -> None:
        """Stop, and delete the log file."""
        self.stop()
        if os.path.exists(self.log_path):
            os.unlink(self.log_path)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.cleanup()
