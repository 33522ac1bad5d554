"""Shared pieces of the command-line tools: the parser, path checks and error exits.

Every tool builds its parser from here with nothing heavier than the standard library imported,
so that `--help` and a bad argument answer at once; what does the work is imported after the
arguments are checked. The path types check inputs and outputs before any work starts.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import textwrap
from pathlib import Path


def fail(message: str) -> None:
    """Print the error the way a user reads it (one line, no traceback) and exit 2."""
    print(f'error: {message}', file=sys.stderr)
    sys.exit(2)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with its errors on one line, as `fail` prints them, and exit 2."""

    def error(self, message: str) -> None:
        fail(f'{self.prog}: {message} (see {self.prog} --help)')


class HelpFormatter(argparse.HelpFormatter):
    """Each option's default once, where there is one to say; prose wrapped to the terminal.

    Indented paragraphs (lists, the examples) are kept as written.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ''
        default = action.default
        if (action.required or default in (None, False, '', [], argparse.SUPPRESS)
                or 'default' in text):
            return text
        return f'{text} (default: %(default)s)'

    # never break inside an option or a command name (--branch-from, cospeech-bringup)
    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(' '.join(text.split()), width, break_on_hyphens=False)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return '\n\n'.join(
            paragraph if '\n ' in paragraph or paragraph[:1].isspace()
            else textwrap.fill(' '.join(paragraph.split()), width, initial_indent=indent,
                               subsequent_indent=indent, break_on_hyphens=False)
            for paragraph in text.split('\n\n'))


def parser(prog: str, description: str, examples: str) -> ArgumentParser:
    """A tool's parser, with its examples after the options."""
    return ArgumentParser(prog=prog, description=textwrap.dedent(description).strip(),
                          epilog='examples:\n' + examples, formatter_class=HelpFormatter)


def subparser(subparsers, name: str, description: str) -> ArgumentParser:
    """A sub-command's parser with the tool's formatter and error handling."""
    return subparsers.add_parser(name, help=description, description=description,
                                 formatter_class=HelpFormatter)


# --- argument types: each checks a path when the arguments are parsed ----------------------

def input_file(text: str) -> str:
    """An existing, readable file."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{text} is a folder, not a file')
    if not path.is_file():
        raise argparse.ArgumentTypeError(f'{text} does not exist')
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f'{text} is not readable')
    return text


def input_folder(text: str) -> str:
    """An existing folder."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f'{text} does not exist')
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f'{text} is a file, not a folder')
    return text


def input_path(text: str) -> str:
    """An existing file or folder."""
    if not Path(text).exists():
        raise argparse.ArgumentTypeError(f'{text} does not exist')
    return text


def output_file(*suffixes: str):
    """A file to write: one of `suffixes`, in a folder that exists and is writable."""

    def check(text: str) -> str:
        path = Path(text)
        if suffixes and not text.endswith(suffixes):
            raise argparse.ArgumentTypeError(f'{text} must end in {" or ".join(suffixes)}')
        if path.is_dir():
            raise argparse.ArgumentTypeError(f'{text} is a folder; give a file name')
        folder = path.parent
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(
                f'cannot write {text}: the folder {folder} does not exist (create it first)')
        if not os.access(folder, os.W_OK):
            raise argparse.ArgumentTypeError(f'cannot write {text}: {folder} is not writable')
        return text

    return check


def output_folder(text: str) -> str:
    """A folder to write into: an existing folder, or one that can be created."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f'{text} is a file, not a folder')
    ancestor = path.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise argparse.ArgumentTypeError(f'cannot create {text}: {ancestor} is a file')
    if not os.access(ancestor, os.W_OK):
        raise argparse.ArgumentTypeError(f'cannot write into {text}: {ancestor} is not writable')
    return text


def new_folder(text: str) -> str:
    """A folder to create, which must not exist yet (a bag)."""
    if Path(text).exists():
        raise argparse.ArgumentTypeError(f'{text} exists already: remove it or choose another')
    return output_folder(text)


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
    else:
        np.save(path, table)
