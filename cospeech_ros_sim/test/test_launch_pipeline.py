"""The integration scenarios as a launch_testing test, for full ROS 2 installs.

`colcon test --packages-select cospeech_ros_sim` (or `launch_test test/test_launch_pipeline.py`)
starts gesture.launch.py with the simulated arm, waits for the nodes with
launch_testing_ros.WaitForTopics, replays bags of espeak-ng speech and applies the same checks as
test_integration.py (pipeline_checks.py). Where launch_testing is missing (the PyPI wheels) the
module is skipped and test_integration.py runs the same scenarios on the executables directly.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import threading
import unittest
from pathlib import Path

import pytest

# pytest puts this folder and cospeech_ros's test folder on sys.path for their helpers
# (pipeline_checks, waiting); `launch_test FILE` imports the file by path and does not, so a run
# outside pytest needs them here.
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'cospeech_ros' / 'test'))
sys.path.insert(0, str(Path(__file__).resolve().parent))

pytest.importorskip(
    'launch_testing', reason='launch_testing is not installed (it comes with a ROS 2 install, not '
    'with the PyPI wheels); test_integration.py runs the same scenarios without it')

import launch
import launch_testing
import launch_testing.actions
import launch_testing.asserts
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch_ros.substitutions import FindPackageShare
from launch_testing_ros import WaitForTopics
from pipeline_checks import TopicLog, check_all, play_and_collect
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.ros.bag import write_audio_bag

START_NS = 1_750_000_000 * 1_000_000_000
UTTERANCES = {'english': ('en-us', 'Hello! I am a robot, and when I speak my arms move with my voice.'),
              'japanese': ('ja', 'こんにちは。私はロボットです。今日はいい天気ですね。'),
              'very_short': ('en-us', 'Hi!')}


@pytest.mark.launch_test
def generate_test_description():
    gesture = launch.substitutions.PathJoinSubstitution(
        [FindPackageShare('cospeech_ros'), 'launch', 'gesture.launch.py'])
    return launch.LaunchDescription([
        launch.actions.IncludeLaunchDescription(PythonLaunchDescriptionSource(gesture),
                                                launch_arguments={'use_sim_arm': 'true'}.items()),
        launch_testing.actions.ReadyToTest(),
    ])


class TestReplayedSpeech(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rclpy.init()
        cls.node = rclpy.create_node('launch_pipeline_test')
        cls.log = TopicLog(cls.node)
        cls.executor = SingleThreadedExecutor()
        cls.executor.add_node(cls.node)
        cls.thread = threading.Thread(target=cls.executor.spin, daemon=True)
        cls.thread.start()
        cls.tmp = Path(tempfile.mkdtemp())
        cls.audio = {}
        for name, (voice, text) in UTTERANCES.items():
            wav = cls.tmp / f'{name}.wav'
            subprocess.run(['espeak-ng', '-v', voice, '-w', str(wav), text], check=True)
            cls.audio[name] = read_wav(wav)
            write_audio_bag(cls.audio[name], cls.tmp / name, start_ns=START_NS)

    @classmethod
    def tearDownClass(cls):
        cls.executor.shutdown()
        cls.node.destroy_node()
        rclpy.try_shutdown()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def replay_and_check(self, name):
        # raises when the nodes publish nothing within the timeout
        with WaitForTopics([('/joint_states', JointState), ('/diagnostics', DiagnosticArray)],
                           timeout=60.0):
            pass
        self.log.wait_for_publishers()
        run = play_and_collect(self.node, self.log, self.tmp / name)
        check_all(run, len(extract_prosody(self.audio[name])), START_NS, 0.02)

    def test_english(self):
        self.replay_and_check('english')

    def test_japanese(self):
        self.replay_and_check('japanese')

    def test_very_short(self):
        self.replay_and_check('very_short')


@launch_testing.post_shutdown_test()
class TestShutdown(unittest.TestCase):
    def test_nodes_exit_cleanly(self, proc_info, proc_output):
        # SIGINT from launch: each node ends with status 0 and no traceback (ros/node_tools.py)
        launch_testing.asserts.assertExitCodes(proc_info, allowable_exit_codes=[0])
        for process in proc_info.process_names():
            text = ''.join(o.text.decode(errors='replace') for o in proc_output[process])
            assert 'Traceback' not in text, f'{process}:\n{text[-3000:]}'
            assert 'KeyboardInterrupt' not in text, f'{process}:\n{text[-3000:]}'
