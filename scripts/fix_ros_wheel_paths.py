"""Point the ROS wheels' CMake files at this interpreter's include dirs.

Some *.cmake files installed by the ros-* wheels under $VIRTUAL_ENV/share name the include dirs of
the machine the wheels were built on (/opt/python/cp311-cp311/...), and CMake then fails with
"includes non-existent path". No tool rewrites them, so this does; it is run after every pip
install and is a no-op when nothing is left to fix.
"""

import pathlib
import sys
import sysconfig

import numpy

BUILD_PYTHON = '/opt/python/cp311-cp311'
REPLACEMENTS = {
    f'{BUILD_PYTHON}/lib/python3.11/site-packages/numpy/_core/include': numpy.get_include(),
    f'{BUILD_PYTHON}/include/python3.11': sysconfig.get_paths()['include'],
}


def main(venv: str) -> int:
    fixed = 0
    for path in pathlib.Path(venv, 'share').rglob('*.cmake'):
        text = path.read_text(errors='surrogateescape')
        if BUILD_PYTHON not in text:
            continue
        for old, new in REPLACEMENTS.items():
            text = text.replace(old, new)
        path.write_text(text, errors='surrogateescape')
        fixed += 1
    if fixed:
        print(f'[setup] fixed the include paths in {fixed} CMake files of the ROS wheels')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
