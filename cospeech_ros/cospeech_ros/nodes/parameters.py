"""Every parameter of every node of the package, declared once.

Each entry says the name, the default (and with it the type), the range or the choices, whether it
is read-only, and what it does. The nodes declare their parameters from here (ranges and read-only
as ROS descriptors, so `ros2 param describe` shows them; choices checked at configure);
config/gesture.yaml carries these defaults and docs/ros.md these tables, written by

    scripts/env.sh python -m cospeech_ros.nodes.parameters docs/ros.md

and `test_parameters.py` fails when either differs from this file.
"""

from __future__ import annotations

import argparse
import re
from dataclasses import dataclass
from pathlib import Path

from cospeech_ros.features.streaming import (
    DEFAULT_CONTEXT,
    DEFAULT_HOP_FRAMES,
    DEFAULT_LOOKAHEAD,
    MIN_CONTEXT,
)
from cospeech_ros.model.generate import MODEL_CHUNK_FRAMES
from cospeech_ros.retarget.playback import SEMANTICS
from cospeech_ros.ros.audio import AUDIO_MESSAGES
from cospeech_ros.speech.playout import SPEECH_LATENCY
from cospeech_ros.streaming.gesture_stream import StreamSettings
from cospeech_ros.streaming.session import SessionSettings

PLAYBACKS = ('wav', 'null', 'AudioStamped', 'AudioData')
GESTURES = ('utterance', 'stream')
UTTERANCE_OUTPUTS = ('topic', 'action')


@dataclass(frozen=True)
class Parameter:
    name: str
    default: bool | int | float | str | list
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    @property
    def type_name(self) -> str:
        names = {bool: 'bool', int: 'int', float: 'double', str: 'string', list: 'string[]'}
        return names[type(self.default)]

    def descriptor(self):
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

        text = self.description + (f' (one of: {", ".join(self.choices)})' if self.choices else '')
        descriptor = ParameterDescriptor(description=text, read_only=self.read_only)
        if self.low is not None and isinstance(self.default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.low), to_value=float(self.high), step=0.0)]
        elif self.low is not None:
            descriptor.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high),
                                                     step=1)]
        if isinstance(self.default, list):
            from rcl_interfaces.msg import ParameterType

            descriptor.type = ParameterType.PARAMETER_STRING_ARRAY
        return descriptor

    def check(self, value) -> None:
        """ValueError with what to set when `value` is not one of the choices."""
        if self.choices and value not in self.choices:
            raise ValueError(f'{self.name} must be one of {", ".join(self.choices)}, got {value!r}')


AUTOSTART = Parameter('autostart', False, 'configure and activate at start, without a lifecycle '
                      'manager (managed:=false launches and cospeech-bringup --unmanaged set it); '
                      'a failure then ends the process with status 1', read_only=True)
_STREAM, _SESSION = StreamSettings(), SessionSettings()

NODES: dict[str, tuple[Parameter, ...]] = {
    'prosody_node': (
        AUTOSTART,
        Parameter('lookahead', DEFAULT_LOOKAHEAD, 's of audio beyond a frame before it is published '
                  '(latency against agreement with the offline features)', 0.04, 2.0),
        Parameter('context', DEFAULT_CONTEXT, 's of past audio in every analysis window', MIN_CONTEXT,
                  5.0),
        Parameter('hop_frames', DEFAULT_HOP_FRAMES, '20 fps frames analysed per window', 1, 20),
        Parameter('max_stamp_jump', 0.05, 's a chunk\'s stamp may differ from the expected one '
                  'before the stream restarts', 0.001, 5.0),
        Parameter('frame_id', '', 'frame_id of Prosody (empty: the audio\'s)'),
        Parameter('audio_message', 'AudioChunk', 'message type on robot_speech (AudioDataStamped: '
                  'ros-drivers audio_common, its format on robot_speech_info; AudioStamped: mgonzs13 '
                  'audio_common)', choices=AUDIO_MESSAGES, read_only=True),
    ),
    'gesture_node': (
        AUTOSTART,
        Parameter('model', '', 'model bundle (.safetensors), or a shipped one: default (empty: the '
                  'stochastic CGAN) or baseline (deterministic)', read_only=True),
        Parameter('robot', 'sim', 'robot config: sim, nao, pepper or a YAML file', read_only=True),
        Parameter('controller', '', 'controller name: trajectories go to <controller>/joint_trajectory '
                  '(relative); empty = the robot config\'s', read_only=True),
        Parameter('head', True, 'move the head joints too (false: leave them to a gaze or attention '
                  'system; the controller must then allow partial goals)', read_only=True),
        Parameter('frame_id', 'torso', 'frame of the skeleton and the markers'),
        Parameter('context_frames', _STREAM.context_frames, 'past 20 fps frames per generator window',
                  0, 400),
        Parameter('lookahead_frames', _STREAM.lookahead_frames, 'future frames a frame waits for before '
                  'it is final', 0, 60),
        Parameter('hop_frames', _STREAM.hop_frames, 'frames per generator run (a trajectory each)', 1, 20),
        Parameter('blend_frames', _STREAM.blend_frames, 'cross-fade length at a seam between windows', 0, 60),
        Parameter('chunk_frames', MODEL_CHUNK_FRAMES, 'Algorithm 1\'s F in frames; -1 = the model\'s own '
                  '(chosen on dev), 0 = one noise vector per utterance', -1, 1000),
        Parameter('pause_frames', MODEL_CHUNK_FRAMES, 'noise chunks also start at each phrase onset '
                  'after a pause of this many unvoiced frames; -1 = the model\'s own (chosen on dev), '
                  '0 = Algorithm 1\'s fixed chunks only', -1, 100),
        Parameter('silence_gate_db', 0.0, 'unvoiced frames more than this many dB under the voiced '
                  'median intensity so far in the stream (its last 60 s of voice) read as silence, '
                  'as the training speech\'s pauses are: for speech with a noise floor (a '
                  'microphone, a recording, a neural voice); 0 = off, the features as they are',
                  0.0, 60.0),
        Parameter('seed', _STREAM.seed, 'seed of the noise the generator draws', 0, 2**31 - 1),
        Parameter('rest_after', _SESSION.rest_after, 's without voice before gliding to rest', 0.1, 30.0),
        Parameter('transition', _SESSION.transition, 's to glide to or from rest', 0.05, 5.0),
        Parameter('lead_time', _SESSION.lead_time, 's from planning a hop to its first new point; the '
                  'hop leads in with the motion the controller executes until then, so it may reach '
                  'the controller up to lead_time - 50 ms late and still join seamlessly', 0.06, 2.0),
        Parameter('latency', _SESSION.latency, 's from a frame\'s audio stamp to when its motion plays '
                  f'(on ~/latency for speech_node to delay its sound by; speech:=true sets '
                  f'{SPEECH_LATENCY}); 0 = as soon as possible (a microphone)', 0.0, 5.0),
        Parameter('joint_states_topic', 'joint_states', 'measured joint states, to notice trajectories '
                  'the arm did not execute', read_only=True),
        Parameter('utterance_output', 'topic', 'where a published GenerateGesture utterance goes: topic '
                  '(<controller>/joint_trajectory) or action (<controller>/follow_joint_trajectory: '
                  'the service answers once the controller has played it)',
                  choices=UTTERANCE_OUTPUTS, read_only=True),
        Parameter('resync_threshold', _SESSION.resync_threshold, 'rad beyond velocity x lead_time '
                  'that a trajectory\'s first point may lie from the measured joints before it is '
                  'planned again from them; 0 = never', 0.0, 3.2),
        Parameter('acceleration_scale', _SESSION.acceleration_scale, 'fraction of each joint\'s '
                  'acceleration limit the motion is planned with (the margin lets an arm that lags '
                  'its commands follow a reversal)', 0.1, 1.0, read_only=True),
    ),
    'speech_node': (
        AUTOSTART,
        Parameter('voice', 'en-us', 'espeak-ng voice (espeak-ng --voices)'),
        Parameter('words_per_minute', 150, 'speaking rate (espeak-ng)', 80, 450),
        Parameter('playback', 'wav', 'where the sound goes: wav (<wav_folder>/utterance-NNNN.wav and '
                  '.json: when each block played, the words), null, AudioStamped (mgonzs13 '
                  'audio_player_node on speaker) or AudioData (ros-drivers audio_play on speaker, '
                  'S16LE mono 22050 Hz)', choices=PLAYBACKS, read_only=True),
        Parameter('wav_folder', '~/.ros/cospeech_ros/speech', 'with playback wav: where the WAVs and '
                  'their .json go', read_only=True),
        Parameter('latency', -1.0, 's from a sample\'s stamp to when it sounds (gestures: stream); '
                  'negative = follow gesture_node/latency', -1.0, 5.0),
        Parameter('output_latency', 0.0, 's the audio output itself takes to sound a block (a device '
                  'buffer, a player node): blocks go out that much earlier', 0.0, 1.0),
        Parameter('gesture_node', 'gesture_node', 'gesture_node\'s name: its generate_gesture service, '
                  'latency, stop and parameters', read_only=True),
        Parameter('gestures', 'utterance', 'utterance: each utterance\'s gestures generated whole '
                  'before its sound starts (gesture_node/generate_gesture); stream: the audio streamed '
                  'to prosody_node as it is spoken, its sound played gesture_node/latency later',
                  choices=GESTURES, read_only=True),
    ),
    'naoqi_bridge_node': (
        Parameter('robot', 'nao', 'robot config: nao, pepper or a YAML file', read_only=True),
        Parameter('controller', '', 'trajectories come on <controller>/joint_trajectory (empty = the '
                  'robot config\'s)', read_only=True),
        Parameter('head', True, 'send the head joints too (false: leave them to a gaze or attention '
                  'system)', read_only=True),
        Parameter('rate', 20.0, 'joint_angles messages per second', 5.0, 50.0),
    ),
    'sim_arm_node': (
        Parameter('robot', 'sim', 'robot config: sim, nao, pepper or a YAML file', read_only=True),
        Parameter('controller', '', 'controller name (empty = the robot config\'s)', read_only=True),
        Parameter('rate', 100.0, 'control rate of the simulated controller (Hz)', 10.0, 1000.0),
        Parameter('active', True, 'accept trajectories (false: reject all, like an inactive '
                  'controller)'),
        Parameter('semantics', 'jazzy', 'whose joint_trajectory_controller to behave like',
                  choices=SEMANTICS, read_only=True),
        Parameter('interpolate_from_desired_state', True, 'join a new trajectory from the last '
                  'commanded state (true, as config/controllers.yaml sets for streaming) or from the '
                  'measured one', read_only=True),
        Parameter('allow_partial_joints_goal', False, 'accept trajectories for some of the joints '
                  '(the others hold)', read_only=True),
    ),
    'live_view_node': (
        Parameter('robot', 'sim', 'robot config whose URDF is shown: sim, nao, pepper, or a YAML with '
                  '<name>.urdf beside it or on the canonical chain', read_only=True),
        Parameter('robot_description_file', '', 'a URDF to show instead (e.g. your robot\'s full '
                  'one); empty = the robot config\'s', read_only=True),
        Parameter('host', '127.0.0.1', 'address to listen on (0.0.0.0: every interface)',
                  read_only=True),
        Parameter('port', 8765, 'WebSocket port (0 = any free port, logged at start)', 0, 65535),
        Parameter('rate', 30.0, 'most /tf updates per second sent to viewers', 1.0, 200.0),
    ),
    'lifecycle_manager': (
        Parameter('node_names', ['prosody_node', 'gesture_node'], 'the managed nodes, configured then '
                  'activated in this order (the launch sets the ones it starts)', read_only=True),
        Parameter('transition_timeout', 30.0, 's to wait for a node\'s lifecycle services and for each '
                  'of its transitions', 1.0, 600.0, read_only=True),
    ),
}


def declare(node, name: str) -> None:
    """Declare node `name`'s parameters on `node` (an rclpy Node), with their descriptors."""
    for p in NODES[name]:
        node.declare_parameter(p.name, p.default, p.descriptor())


def check_choices(node, name: str) -> None:
    """ValueError naming the parameter when one of node `name`'s choices is not set to a choice."""
    for p in NODES[name]:
        p.check(node.get_parameter(p.name).value)


# -- docs/ros.md ------------------------------------------------------------------------------------
BEGIN = '<!-- parameters of {} (written by cospeech_ros/nodes/parameters.py) -->'
END = '<!-- end of parameters -->'


def _cell(value) -> str:
    if isinstance(value, bool):
        return f'`{str(value).lower()}`'
    if isinstance(value, list):
        return '`[' + ', '.join(value) + ']`'
    return f'`{value}`' if value != '' else '(empty)'


def markdown(name: str) -> str:
    """Node `name`'s parameter table, between the markers docs/ros.md holds it in."""
    rows = ['| parameter | type | default | range or choices | what it does |',
            '| --- | --- | --- | --- | --- |']
    for p in NODES[name]:
        limits = ', '.join(f'`{c}`' for c in p.choices) if p.choices else \
            f'{p.low:g} … {p.high:g}' if p.low is not None else ''
        rows.append(f'| `{p.name}` | {p.type_name}{" (read-only)" if p.read_only else ""} | '
                    f'{_cell(p.default)} | {limits} | {p.description} |')
    return '\n'.join([BEGIN.format(name), *rows, END])


def write_docs(path: Path) -> list[str]:
    """Rewrite each node's table in `path`; the names of the tables rewritten."""
    text = path.read_text()
    done = []
    for name in NODES:
        pattern = re.compile(re.escape(BEGIN.format(name)) + r'.*?' + re.escape(END), re.S)
        if pattern.search(text):
            table = markdown(name)
            text = pattern.sub(lambda _, table=table: table, text)
            done.append(name)
    path.write_text(text)
    return done


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description='Write the parameter tables of docs/ros.md from this file.')
    p.add_argument('docs', type=Path, help='the Markdown file holding the tables (docs/ros.md)')
    args = p.parse_args(argv)
    print(f'{args.docs}: tables of {", ".join(write_docs(args.docs))} written')


if __name__ == '__main__':
    main()
