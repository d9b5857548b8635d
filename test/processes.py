"""Real node processes for the system tests, always stopped, their output kept for failures."""
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


class Process:
    def __init__(self, args, name: str, env=None):
        self.name = name
        self.log = tempfile.NamedTemporaryFile(prefix=f"rospo-{name}-", suffix=".log", delete=False)
        full_env = dict(os.environ)
        full_env.update(env or {})
        if "ROS_AUTOMATIC_DISCOVERY_RANGE" not in (env or {}):   # a test that sets it means it
            full_env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT, env=full_env,
                                     start_new_session=True)

    def output(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text(errors="replace")

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self, sig=signal.SIGKILL) -> None:
        if self.alive():
            os.killpg(self.proc.pid, sig)

    def stop(self, grace: float = 5.0) -> None:
        if self.alive():
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


def python(code: str, name: str, env=None) -> Process:
    return Process([sys.executable, "-c", code], name, env)


def wait_for(predicate, timeout: float, what: str, poll: float = 0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
