"""One description of the nodes, parameters and remappings, for launch files and bringup.

Launch files (launch/*.launch.py) turn it into launch_ros Node actions on a ROS install; the
in-process bringup (cospeech-bringup) composes the same nodes from the same YAML where
`ros2 launch` does not exist. Tests import it to check both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cospeech_ros.speech.playout import SPEECH_LATENCY

PACKAGE = 'cospeech_ros'
# The simulated arm, RViz and the demos: the desktop's package, not on a robot.
SIM_PACKAGE = 'cospeech_ros_sim'


def share_file(*parts: str, package: str = PACKAGE) -> str:
    """A file of an installed package's share folder (or of the source tree beside this one)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return str(Path(get_package_share_directory(package), *parts))
    except (ImportError, LookupError, ValueError):
        return str(Path(__file__).resolve().parents[2].joinpath(package, *parts))


def installed(package: str) -> bool:
    """Whether ament knows `package` (on the PyPI wheels: whether colcon built it here)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        get_package_prefix(package)
        return True
    except PackageNotFoundError:
        return False


def default_params_file() -> Path:
    """config/gesture.yaml of the installed package (or of the source tree)."""
    return Path(share_file('config', 'gesture.yaml'))


@dataclass(frozen=True)
class NodeSpec:
    executable: str         # console script, also the node name
    parameters: dict = field(default_factory=dict)     # overrides on top of the YAML
    remappings: tuple[tuple[str, str], ...] = ()
    package: str = PACKAGE


OUTPUTS = ('trajectory', 'naoqi')
# the managed (lifecycle) nodes, which lifecycle_manager brings to active in this order
MANAGED = ('prosody_node', 'gesture_node', 'speech_node')
TRUE, FALSE = ('true', '1', 'yes', 'on'), ('false', '0', 'no', 'off')


def parse_bool(name: str, value) -> bool:
    """A launch argument's boolean: true/false, 1/0, yes/no, on/off (any case), else an error."""
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in TRUE:
        return True
    if text in FALSE:
        return False
    raise ValueError(f'{name}:={value!r} is not a boolean: use true or false')


def node_specs(robot: str = 'sim', controller: str = '', model: str = '',
               use_sim_arm: bool = False, audio_topic: str = 'robot_speech', output: str = 'trajectory',
               head: bool = True, speech: bool = False, live_view: bool = False,
               managed: bool = True) -> list[NodeSpec]:
    """The nodes of the pipeline.

    `managed`: lifecycle_manager brings prosody_node, gesture_node and speech_node to active (and
    ends the run if one fails); else each configures and activates itself (`autostart`).

    `speech`: also speech_node (text -> the robot's speech on `audio_topic`, played in sync).

    `live_view`: also live_view_node (cospeech_ros_sim): the robot in Foxglove, without RViz.

    `output`: trajectories for joint_trajectory_controller, or 'naoqi' to also run
    naoqi_bridge_node, which plays them to naoqi_driver2's joint_angles.
    """
    if output not in OUTPUTS:
        raise ValueError(f'output:={output!r}: use one of {OUTPUTS}')
    overrides = {'robot': robot, 'controller': controller, 'head': head}
    specs = [NodeSpec('prosody_node', remappings=(('robot_speech', audio_topic),)),
             NodeSpec('gesture_node', dict(overrides, model=model))]
    if output == 'naoqi':
        specs.append(NodeSpec('naoqi_bridge_node', dict(overrides)))
    if speech:      # gesture_node holds its motion to audio + latency; speech_node plays as late
        specs[1] = NodeSpec('gesture_node', dict(specs[1].parameters, latency=SPEECH_LATENCY))
        specs.append(NodeSpec('speech_node', remappings=(('robot_speech', audio_topic),)))
    if use_sim_arm:
        specs.append(NodeSpec('sim_arm_node', {'robot': robot, 'controller': controller,
                                               'allow_partial_joints_goal': not head},
                              package=SIM_PACKAGE))
    if live_view:
        specs.append(NodeSpec('live_view_node', {'robot': robot}, package=SIM_PACKAGE))
    lifecycle = [s.executable for s in specs if s.executable in MANAGED]
    if managed:
        return [*specs, NodeSpec('lifecycle_manager', {'node_names': lifecycle})]
    return [NodeSpec(s.executable, dict(s.parameters, autostart=True), s.remappings, s.package)
            if s.executable in MANAGED else s for s in specs]


def check_arguments(robot: str, model: str, params: str, use_sim_arm: bool = False,
                    live_view: bool = False) -> None:
    """Refuse, before anything starts, what would leave a launch half up.

    An unknown robot, a model or parameters file that does not exist, the simulated arm or the
    live view where their package (or the Foxglove SDK) is not installed.
    """
    import importlib.util

    from cospeech_ros.retarget.robot import RobotConfig

    RobotConfig.load(robot)
    for wanted, what in ((use_sim_arm, 'the simulated arm'), (live_view, 'the live view')):
        if wanted and not installed(SIM_PACKAGE):
            raise ValueError(f'{what} is in {SIM_PACKAGE}, which is not installed: build it beside '
                             f'cospeech_ros (`make demo` does), or run without {what}')
    if live_view and importlib.util.find_spec('foxglove') is None:
        raise ValueError('the live view needs the Foxglove SDK: pip install foxglove-sdk '
                         '(requirements/sim.txt), or run without the live view')
    from cospeech_ros.model.generate import SHIPPED

    if model and model not in SHIPPED and not Path(model).is_file():
        raise ValueError(f'model:={model}: no such file (or a shipped model: {", ".join(SHIPPED)})')
    if params and not Path(params).is_file():
        raise ValueError(f'params:={params}: no such file')


def stop_the_launch(event, context):
    """A launched process's on_exit: its exit ends the launch.

    A failed one makes `ros2 launch` fail too (a plain Shutdown would end it with status 0).
    """
    from launch.actions import Shutdown

    if event.returncode:
        raise RuntimeError(f'{event.action.name} exited with status {event.returncode}: see its '
                           f'log above; stopping the launch')
    return [Shutdown(reason=f'{event.action.name} exited')]
