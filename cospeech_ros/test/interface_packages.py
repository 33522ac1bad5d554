"""ROS interface packages that are not among the wheels (naoqi_bridge_msgs, ...).

Built from their message definitions (test/interfaces/<package>/) in a temporary colcon
workspace, so that the nodes' optional integrations are tested against the real types on the
wire.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

DEFINITIONS = Path(__file__).parent / 'interfaces'

CMAKE = '''cmake_minimum_required(VERSION 3.8)
project({name})
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
{finds}
rosidl_generate_interfaces(${{PROJECT_NAME}}
  {files}
  DEPENDENCIES {deps})
ament_package()
'''

PACKAGE_XML = '''<?xml version="1.0"?>
<package format="3">
  <name>{name}</name>
  <version>0.0.0</version>
  <description>{name} built from its message definitions for the cospeech_ros tests</description>
  <maintainer email="test@example.com">test</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
{depends}
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
'''


def build_interfaces(workspace: Path, name: str, dependencies: tuple[str, ...],
                     definitions: str = '') -> dict[str, str]:
    """colcon-build package `name` from test/interfaces/<definitions or name>; the environment
    that finds it. (`definitions`: the two audio_common variants share one package name.)"""
    source = workspace / 'src' / name
    shutil.copytree(DEFINITIONS / (definitions or name), source)
    files = sorted(str(p.relative_to(source)) for p in source.rglob('*')
                   if p.suffix in ('.msg', '.srv', '.action'))
    (source / 'CMakeLists.txt').write_text(CMAKE.format(
        name=name, finds='\n'.join(f'find_package({d} REQUIRED)' for d in dependencies),
        files='\n  '.join(f'"{f}"' for f in files), deps=' '.join(dependencies)))
    (source / 'package.xml').write_text(PACKAGE_XML.format(
        name=name, depends='\n'.join(f'  <depend>{d}</depend>' for d in dependencies)))
    install = workspace / 'install'
    result = subprocess.run(
        [str(Path(sys.executable).parent / 'colcon'), 'build', '--merge-install',
         '--base-paths', str(workspace / 'src'),
         '--build-base', str(workspace / 'build'), '--install-base', str(install),
         '--cmake-args', '-DBUILD_TESTING=OFF', f'-DPython3_EXECUTABLE={sys.executable}'],
        cwd=workspace, capture_output=True, text=True, timeout=600)
    if result.returncode:
        raise RuntimeError(f'building {name} failed:\n{result.stdout[-4000:]}\n{result.stderr[-4000:]}')
    site = next((install / 'lib').glob('python3*/site-packages'))
    join = lambda *parts: os.pathsep.join(p for p in parts if p)  # noqa: E731
    return {'PYTHONPATH': join(str(site), os.environ.get('PYTHONPATH')),
            'LD_LIBRARY_PATH': join(str(install / 'lib'), os.environ.get('LD_LIBRARY_PATH')),
            'AMENT_PREFIX_PATH': join(str(install), os.environ.get('AMENT_PREFIX_PATH'))}
