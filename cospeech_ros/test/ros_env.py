"""Isolation for tests that start ROS processes: own domain, localhost discovery, temp logs."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
from pathlib import Path


def isolated_ros_env(log_dir) -> dict:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(random.Random().randint(1, 100)),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_LOG_DIR=str(log_dir),
               PYTHONUNBUFFERED='1')
    return env


TRAINING_ONLY = ('torch', 'sklearn', 'matplotlib')   # not in requirements/runtime.txt


def without_packages(env: dict, folder, names=TRAINING_ONLY) -> dict:
    """`env` in which importing any of `names` fails, as on a robot with the runtime profile.

    Each name becomes a package that raises ImportError, first on PYTHONPATH (which the ROS
    wheels' re-exec keeps).
    """
    for name in names:
        package = Path(folder) / name
        package.mkdir(parents=True, exist_ok=True)
        (package / '__init__.py').write_text(
            f'raise ImportError("{name} is not installed: runtime profile (test block)")\n')
    return dict(env, PYTHONPATH=os.pathsep.join(filter(None, [str(folder), env.get('PYTHONPATH')])))


def start_python(code: str, env: dict) -> subprocess.Popen:
    """A child Python in its own process group (so SIGINT reaches it and only it)."""
    return subprocess.Popen([sys.executable, '-c', code], env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> tuple[str, str]:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            return proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.communicate()
