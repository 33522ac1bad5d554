#!/usr/bin/env python3
"""Refresh rosdep/rosdistro-keys.yaml: which of the keys our package.xml files use ros/rosdistro has.

rosdep resolves a key from rosdistro's rosdep/*.yaml (system and pip packages) or, for ROS
packages, from <distro>/distribution.yaml. CI has no network, so test_rosdep.py checks every key
against this committed extract instead; rerun this after adding a dependency:

    scripts/env.sh python scripts/rosdistro_keys.py                  # rosdistro master over HTTPS
    scripts/env.sh python scripts/rosdistro_keys.py --rosdistro ~/src/rosdistro   # a checkout

Keys rosdistro lacks are listed at the end: define them in rosdep/cospeech.yaml.
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
import urllib.request
from pathlib import Path

import yaml
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[1]
# every package of the workspace (a folder of the repository with a package.xml)
PACKAGES = tuple(sorted(p.parent.name for p in REPO.glob('*/package.xml')))
RULE_FILES = ('rosdep/base.yaml', 'rosdep/python.yaml')
DEFAULT_SOURCE = 'https://raw.githubusercontent.com/ros/rosdistro/master'
DEPENDENCY_KINDS = ('build_depends', 'buildtool_depends', 'build_export_depends',
                    'buildtool_export_depends', 'exec_depends', 'test_depends', 'doc_depends')


def used_keys() -> set[str]:
    """Every dependency key of the workspace's package.xml files, less the workspace's packages."""
    keys = set()
    for name in PACKAGES:
        package = parse_package(str(REPO / name))
        for kind in DEPENDENCY_KINDS:
            keys |= {d.name for d in getattr(package, kind)}
    return keys - set(PACKAGES)


def read(source: str, relative: str) -> dict:
    if source.startswith(('http://', 'https://')):
        with urllib.request.urlopen(f'{source}/{relative}', timeout=60) as response:
            return yaml.safe_load(response.read())
    path = Path(source).expanduser() / relative
    if not path.is_file():
        sys.exit(f'{path} not found: pass --rosdistro a checkout of github.com/ros/rosdistro')
    return yaml.safe_load(path.read_text())


def released_packages(distribution: dict) -> set[str]:
    """The package names rosdep can resolve for a distro: released repositories' packages."""
    names = set()
    for repo_name, repo in (distribution.get('repositories') or {}).items():
        release = repo.get('release')
        if release:
            names |= set(release.get('packages') or [repo_name])
    return names


def describe(source: str) -> str:
    if source.startswith(('http://', 'https://')):
        return source
    commit = subprocess.run(['git', '-C', str(Path(source).expanduser()), 'log', '-1',
                             '--format=%H %cs'], capture_output=True, text=True)
    return f'ros/rosdistro {commit.stdout.strip()}' if commit.returncode == 0 else source


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split('\n\n', 1)[1])
    parser.add_argument('--rosdistro', default=DEFAULT_SOURCE,
                        help='a rosdistro checkout or raw URL base (default: %(default)s)')
    parser.add_argument('--distros', nargs='+', default=['jazzy', 'kilted'])
    parser.add_argument('-o', '--output', type=Path, default=REPO / 'rosdep' / 'rosdistro-keys.yaml')
    args = parser.parse_args(argv)

    keys = used_keys()
    rules = {}
    for relative in RULE_FILES:
        rules.update(read(args.rosdistro, relative))
    system = {k: sorted(rules[k]) for k in sorted(keys & rules.keys())}
    ros = {d: sorted(keys & released_packages(read(args.rosdistro, f'{d}/distribution.yaml')))
           for d in args.distros}
    extract = {
        'source': describe(args.rosdistro),
        'refreshed': datetime.date.today().isoformat(),
        'system_keys': system,   # key -> the platforms its rule covers
        'ros_packages': ros,     # distro -> released packages among our keys
    }
    header = (f'# Written by scripts/rosdistro_keys.py; do not edit. The keys of our package.xml\n'
              f'# files that ros/rosdistro defines ({", ".join(RULE_FILES)}, <distro>/distribution.yaml).\n')
    body = yaml.safe_dump(extract, sort_keys=False, default_flow_style=None, width=100)
    args.output.write_text(header + body)
    print(f'wrote {args.output}: {len(system)} system keys, '
          + ', '.join(f'{d} {len(p)} ROS packages' for d, p in ros.items()))
    missing = sorted(keys - system.keys() - set().union(*map(set, ros.values())))
    if missing:
        print('not in rosdistro (define them in rosdep/cospeech.yaml): ' + ', '.join(missing))
    return 0


if __name__ == '__main__':
    sys.exit(main())
