"""The installed node executables as child processes, as a robot (or ros2 launch) runs them.

Used by the integration tests and the soak benchmark, which need the nodes in processes of
their own (separate executors, GILs and DDS participants) on machines without `ros2 launch`.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from cospeech_ros.launch_description import default_params_file


def executable(name: str) -> Path:
    """lib/cospeech_ros/<name>, where `ros2 run` and launch find it."""
    return Path(get_package_prefix('cospeech_ros')) / 'lib' / 'cospeech_ros' / name


class NodeProcess:
    """One node run as a robot runs it: the executable with the shipped parameters YAML.

    stdout and stderr go to `<log_dir>/<name>.log`, so a test can read what the node logged.
    """

    def __init__(self, name: str, env: dict, log_dir: Path, args: tuple[str, ...] = ()) -> None:
        self.name, self.env, self.args = name, env, args
        self.log_path = Path(log_dir) / f'{name}.log'
        self.proc: subprocess.Popen | None = None
        self.start()

    def start(self) -> None:
        command = [str(executable(self.name)), '--ros-args', '--params-file',
                   str(default_params_file()), *self.args]
        with self.log_path.open('a') as out:
            self.proc = subprocess.Popen(command, env=self.env, stdout=out, stderr=subprocess.STDOUT,
                                         start_new_session=True)

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def output(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path.exists() else ''

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.alive:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode if self.proc else None

    def restart(self) -> None:
        self.stop()
        self.start()

    def rss_mb(self) -> float:
        """Resident memory (MiB) from /proc (Linux; what `ps` shows as RSS)."""
        for line in Path(f'/proc/{self.proc.pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
        raise RuntimeError(f'no VmRSS for {self.name}')
