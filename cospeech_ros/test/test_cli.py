"""The command-line tools as a user meets them: `--help`, its examples, and bad paths."""

from __future__ import annotations

import argparse
import importlib
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from ros_env import executable

REPO = Path(__file__).resolve().parents[2]
# tool -> module, from every package's setup.py (the nodes' executables take ROS arguments)
ENTRY_POINTS = {tool: module for name in ('cospeech_ros', 'cospeech_ros_sim', 'cospeech_ros_training')
                for tool, module in re.findall(r"'(cospeech-[a-z-]+) = ([\w.]+):main'",
                                               (REPO / name / 'setup.py').read_text())}
# what `--help` must not wait for (seconds each to import on a robot's computer)
HEAVY = ('torch', 'sklearn', 'matplotlib', 'rclpy')


def parsers_of(tool: str) -> list[argparse.ArgumentParser]:
    """The tool's parser and its sub-commands' parsers."""
    root = importlib.import_module(ENTRY_POINTS[tool]).build_parser()
    found = [root]
    for action in root._actions:
        if isinstance(action, argparse._SubParsersAction):
            found += list(action.choices.values())
    return found


def test_every_tool_is_here():
    assert len(ENTRY_POINTS) == 12, ENTRY_POINTS


@pytest.mark.parametrize('tool', sorted(ENTRY_POINTS))
def test_help_explains_every_option_and_says_each_default_once(tool):
    for parser in parsers_of(tool):
        unexplained = [a.dest for a in parser._actions if not (a.help or '').strip()]
        assert not unexplained, f'{parser.prog}: options without help: {unexplained}'
        text = parser.format_help()
        assert '(default: None)' not in text and '(default: )' not in text, text
        options = text.split('examples:')[0].split('\noptions:', 1)[-1]
        for entry in re.split(r'\n  (?=-|\w)', options):
            assert entry.count('default') <= 1, f'{parser.prog}: a default said twice in:\n{entry}'


@pytest.mark.parametrize('tool', sorted(ENTRY_POINTS))
def test_help_examples_paste_and_use_real_options(tool):
    """Each example is a whole command once its continuation lines are joined, and names only
    options the tool has."""
    parsers = parsers_of(tool)
    known = {s for p in parsers for a in p._actions for s in a.option_strings}
    subcommands = {p.prog.split()[-1] for p in parsers[1:]}
    lines = parsers[0].epilog.split('examples:\n', 1)[1].splitlines()
    commands, pending = [], ''
    for line in lines:
        assert not line.endswith('\\ '), f'{tool}: a space after a line continuation: {line!r}'
        pending += line.strip()
        if pending.endswith('\\'):
            pending = pending[:-1] + ' '
            continue
        if pending and not pending.startswith('#'):
            commands.append(shlex.split(pending, comments=True))
        pending = ''
    assert not pending, f'{tool}: the last example ends in a line continuation'
    own = [c for c in commands if tool in c]
    assert len(own) >= 2, f'{tool}: fewer than two examples of itself: {commands}'
    for command in commands:
        assert command[0] in ENTRY_POINTS or command[0] in ('ros2', 'torchrun'), \
            f'{tool}: an example line that is no command (a broken continuation?): {command}'
    for command in own:
        args = command[command.index(tool) + 1:]
        if '--ros-args' in args:               # ROS's own arguments follow (cospeech-bringup)
            args = args[:args.index('--ros-args')]
        unknown = [a.split('=')[0] for a in args if a.startswith('-') and a.split('=')[0] not in known
                   and not re.fullmatch(r'-\d.*', a)]
        assert not unknown, f'{tool}: examples use options it does not have: {unknown}'
        if subcommands:
            assert args[0] in subcommands, command


@pytest.mark.parametrize('tool', sorted(ENTRY_POINTS))
def test_help_imports_none_of_the_heavy_libraries(tool):
    """`--help` answers without PyTorch, scikit-learn, matplotlib or rclpy (bench/cli_help.py
    times it)."""
    probe = (f'import importlib, sys\nmain = importlib.import_module({ENTRY_POINTS[tool]!r}).main\n'
             f'try:\n    main(["--help"])\nexcept SystemExit:\n    pass\n'
             f'print("HEAVY", sorted(m for m in {HEAVY!r} if m in sys.modules))')
    result = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'HEAVY []' in result.stdout, f'{tool} --help imported {result.stdout.split("HEAVY")[-1]}'


@pytest.fixture(scope='module')
def files(tmp_path_factory, speech_wav) -> dict[str, Path]:
    root = tmp_path_factory.mktemp('cli')
    (root / 'not_a_wav.wav').write_text('this is text, not audio\n')
    (root / 'existing_bag').mkdir()
    return {'root': root, 'wav': speech_wav, 'text': root / 'not_a_wav.wav',
            'folder': root / 'existing_bag', 'a_file': root / 'not_a_wav.wav'}


# (tool, arguments with {placeholders} from `files`, what the one line says)
BAD_INPUTS = [
    ('cospeech-features', '{wav} -o /nonexistent_dir/x.csv', 'the folder /nonexistent_dir does not exist'),
    ('cospeech-features', '/nonexistent.wav -o {root}/x.csv', '/nonexistent.wav does not exist'),
    ('cospeech-features', '{text} -o {root}/x.csv', 'not_a_wav.wav'),
    ('cospeech-features', '{wav} -o {root}/x.txt', 'must end in .npy or .csv'),
    ('cospeech-generate', '{wav} -o /nonexistent_dir/x.npy', 'the folder /nonexistent_dir does not exist'),
    ('cospeech-generate', '{wav} -o {root}/x.npy --preview {a_file}/x.mp4', 'does not exist'),
    ('cospeech-generate', '{wav} -o {root}/x.npy --model /nonexistent.safetensors', 'nonexistent'),
    ('cospeech-generate', '{wav} -o {root}/x.npy --pause-frames -3', '--pause-frames -1, 0 or more'),
    ('cospeech-demo', '--wav /nonexistent.wav -o {root}/demo_out', '/nonexistent.wav does not exist'),
    ('cospeech-demo', '--wav {text} -o {root}/demo_out', 'not_a_wav.wav'),
    ('cospeech-demo', '-o {a_file}/demo_out', 'is a file'),
    ('cospeech-say', '-o {a_file}', 'is a file, not a folder'),
    ('cospeech-bag', 'record {wav} -o {folder}', 'exists already'),
    ('cospeech-bag', 'play /nonexistent_bag', '/nonexistent_bag does not exist'),
    ('cospeech-bringup', '--params /nonexistent.yaml', '/nonexistent.yaml does not exist'),
    ('cospeech-bringup', '--robot marvin', 'marvin'),
    ('cospeech-prepare', '/nonexistent_corpus -o {root}/x.npz', '/nonexistent_corpus does not exist'),
    ('cospeech-prepare', '{folder} -o /nonexistent_dir/x.npz', 'the folder /nonexistent_dir does not exist'),
    ('cospeech-train', '/nonexistent.npz -o {root}/run', '/nonexistent.npz does not exist'),
    ('cospeech-train', '{a_file} -o {a_file}', 'is a file, not a folder'),
    ('cospeech-select', '{folder} --dataset /nonexistent.npz -o {root}/x.safetensors', 'does not exist'),
    ('cospeech-evaluate', '{a_file} -o {a_file}/eval', 'is a file'),
    ('cospeech-synth-corpus', '{a_file}', 'is a file, not a folder'),
    ('cospeech-import-authors-model', '--corpus /nonexistent --checkpoint {a_file} -o {root}/x.safetensors',
     '/nonexistent does not exist'),
]


@pytest.mark.parametrize(('tool', 'arguments', 'says'), BAD_INPUTS,
                         ids=[f'{t} {a}' for t, a, _ in BAD_INPUTS])
def test_a_bad_path_is_one_clear_line_and_exit_2(files, tool, arguments, says):
    argv = shlex.split(arguments.format(**files))
    before = sorted(p.name for p in files['root'].iterdir())
    result = subprocess.run([str(executable(tool)), *argv], capture_output=True, text=True, timeout=120,
                            cwd=files['root'])
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert len(lines) == 1 and lines[0].startswith('error: '), result.stderr
    assert says in lines[0], lines[0]
    assert 'Traceback' not in result.stdout + result.stderr
    assert sorted(p.name for p in files['root'].iterdir()) == before, 'it wrote something'

