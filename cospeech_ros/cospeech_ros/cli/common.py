"""Shared pieces of the command-line tools: argument help formatting and error exits."""

from __future__ import annotations

import argparse
import importlib
import sys


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in the help, and the examples in the epilog kept as written."""


def parser(prog: str, description: str, examples: str) -> argparse.ArgumentParser:
    return argparse.ArgumentParser(prog=prog, description=description,
                                   epilog='examples:\n' + examples, formatter_class=HelpFormatter)


def fail(message: str) -> None:
    """Print the error the way a user reads it (no traceback) and exit 2."""
    print(f'error: {message}', file=sys.stderr)
    sys.exit(2)


def desktop_module(name: str, option: str):
    """A module of cospeech_ros_sim (figures and videos, with matplotlib).

    A robot's runtime install does not have it: then `option` fails before any work starts.
    """
    try:
        return importlib.import_module(f'cospeech_ros_sim.{name}')
    except ImportError as err:
        fail(f'{option} draws with cospeech_ros_sim and matplotlib, which this install lacks '
             f'({err}). Install them with `make demo` (or `rosdep install --from-paths '
             f'src/cospeech_ros_sim` on a ROS install), or leave {option} out.')


def save_table(path: str, table, header: list[str]) -> None:
    """A (T, D) array as .npy, or as .csv with a header row."""
    import numpy as np

    if path.endswith('.csv'):
        np.savetxt(path, table, delimiter=',', header=','.join(header), comments='', fmt='%.8g')
    elif path.endswith('.npy'):
        np.save(path, table)
    else:
        fail(f'output {path} must end in .npy or .csv')
