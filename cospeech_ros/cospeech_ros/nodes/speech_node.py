"""speech_node: text in, the robot's speech and its gestures out, in sync.

A dialogue manager publishes text on `say` (std_msgs/String, as naoqi_driver2's /speech) or sends
a `skill/say` goal (cospeech_ros_msgs/action/Say: text or audio, start stamp, seed, priority;
feedback while it plays; a result with ROS4HRI's error codes). The node synthesises the text
(speech/tts.py: espeak-ng, or any TextToSpeech) and, with `gestures: utterance` (the default),
hands the whole utterance to gesture_node's generate_gesture service before it plays: its
gestures are generated with the model's full context, sent to the controller stamped to start
with the sound, and the sound starts when the service says. Nothing of it then depends on the
computer keeping up in real time. With `gestures: stream` it streams the samples to prosody_node
on `robot_speech` as they would be spoken instead, and plays them `latency` seconds after their
stamps (gesture_node/latency). Sound goes to `playback`: a WAV file per utterance (with the time
each block played), nothing, or an audio_common player's topic `speaker`.

A new utterance of at least the playing one's priority, or a cancel, stops it at once (sound
within a block of 20 ms) and sends gesture_node/stop, which glides the arm to rest.

A managed node (ros/lifecycle.py): configure checks the voice and the playback (espeak-ng and the
voice must exist, a player's message package must be installed) and creates the publishers;
activate takes text on `say` and goals on `skill/say`; deactivate stops what is playing (the arm
glides to rest) and takes no more.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, Header, String

from cospeech_ros.features.audio import AudioFormatError, encode_pcm
from cospeech_ros.ros.audio import audio_message_type, decode_chunk, encode_audio_stamped
from cospeech_ros.ros.lifecycle import ManagedNode
from cospeech_ros.ros.node_tools import LATENCY_QOS, spin_node
from cospeech_ros.ros.stamps import time_msg, to_ns
from cospeech_ros.speech.playout import SPEECH_LATENCY, CallbackSink, NullSink, UtterancePlayer, WavSink
from cospeech_ros.speech.tts import EspeakNG, Speech, SpeechError
from cospeech_ros_msgs.action import Say
from cospeech_ros_msgs.msg import AudioChunk
from cospeech_ros_msgs.srv import GenerateGesture

# s from asking gesture_node for an utterance's gestures to its sound: gesture_node's lead_time
# (0.15 s by default), and GENERATION_FACTOR x what sending them took lately: GENERATION_FIXED_S
# and a time per second of speech that follows the computer's load (about 5 ms at idle here;
# GENERATION_RATE before the first utterance)
GESTURE_LEAD_S = 0.15
GENERATION_FACTOR = 1.5
GENERATION_FIXED_S = 0.05
GENERATION_RATE = 0.01
AUDIO_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class SpeechNode(ManagedNode):
    EXECUTOR_THREADS = 4     # the action blocks while it plays; cancels and new goals come meanwhile

    def __init__(self, **kwargs) -> None:
        super().__init__('speech_node', **kwargs)
        self.gestures = self.get_parameter('gestures').value
        self.gesture_latency: float | None = None
        self.utterances = 0
        self.generate_ms = 0.0                    # how long the last utterance's gestures took
        self.generation_rate = GENERATION_RATE    # s per s of speech the service took lately
        self.lock = threading.Lock()
        self.current: dict | None = None          # the utterance playing: player, goal, priority

    # -- lifecycle -----------------------------------------------------------------------------
    def configure(self) -> None:
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        try:
            self.tts = EspeakNG(p('voice'), p('words_per_minute'))
        except SpeechError as err:        # what is missing: espeak-ng, or the voice
            raise ValueError(str(err)) from err
        self.new_sink = self._sink_factory(p('playback'))
        gesture = p('gesture_node')
        made = self.made
        self.audio_pub = made(self.create_lifecycle_publisher(AudioChunk, 'robot_speech', AUDIO_QOS))
        self.stop_pub = made(self.create_lifecycle_publisher(Header, f'{gesture}/stop', 10))
        made(self.create_subscription(Float64, f'{gesture}/latency',
                                      lambda msg: setattr(self, 'gesture_latency', msg.data), LATENCY_QOS))
        self.seed_client = made(self._seed_client(gesture))
        self.generate_client = made(self.create_client(GenerateGesture, f'{gesture}/generate_gesture'))

    def activate(self) -> None:
        group = ReentrantCallbackGroup()
        self.live(self.create_subscription(String, 'say', self.on_say, 10, callback_group=group))
        self.live(ActionServer(self, Say, 'skill/say', execute_callback=self.execute,
                               goal_callback=self.on_goal, cancel_callback=self.on_cancel,
                               callback_group=group))
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        self.get_logger().info(f'speech_node: espeak-ng {p("voice")}, playback {p("playback")}, '
                               f'text on {self.resolve_topic_name("say")}, action '
                               f'{self.resolve_topic_name("skill/say")}')

    def deactivate(self) -> None:
        with self.lock:
            playing = self.current
        if playing is not None:
            self.interrupt(playing, 'stopped: deactivated')

    def _sink_factory(self, playback: str):
        """A Sink per utterance: an interrupted one may still be closing when the next starts.

        `playback` is one of parameters.PLAYBACKS (checked at configure).
        """
        if playback == 'wav':
            folder = Path(self.get_parameter('wav_folder').value).expanduser()
            return lambda: WavSink(folder)
        if playback == 'null':
            return NullSink
        if playback == 'AudioStamped':
            kind = audio_message_type('AudioStamped')                # ValueError: what to install
            pub = self.made(self.create_lifecycle_publisher(kind, 'speaker', AUDIO_QOS))
            return lambda: CallbackSink(lambda samples, rate: pub.publish(encode_audio_stamped(
                kind, samples, rate, self.get_clock().now().to_msg())))
        audio_message_type('AudioDataStamped')             # AudioData; ValueError: what to install
        from audio_common_msgs.msg import AudioData
        pub = self.made(self.create_lifecycle_publisher(AudioData, 'speaker', AUDIO_QOS))
        return lambda: CallbackSink(lambda samples, rate: pub.publish(
            AudioData(data=encode_pcm(samples, 'S16LE'))))

    def _seed_client(self, gesture: str):
        from rcl_interfaces.srv import SetParameters
        return self.create_client(SetParameters, f'{gesture}/set_parameters')

    def latency(self) -> float:
        fixed = self.get_parameter('latency').value
        if fixed >= 0:
            return fixed
        if self.gesture_latency is None:
            gesture = self.get_parameter('gesture_node').value
            self.once.warn('no-latency', f'no latency from {gesture}/latency yet (is gesture_node '
                                         f'running?): using {SPEECH_LATENCY} s')
            return SPEECH_LATENCY
        self.once.clear('no-latency')
        if self.gesture_latency <= 0:
            self.once.warn('unsynchronised', 'gesture_node runs with latency 0 (as soon as possible): '
                                             'its motion will lag the sound; set its latency '
                                             f'(launch speech:=true sets {SPEECH_LATENCY} s)')
        else:
            self.once.clear('unsynchronised')
        return self.gesture_latency

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- requests ------------------------------------------------------------------------------
    def on_say(self, msg: String) -> None:
        """Text on the topic: an utterance of normal priority, without a caller to answer."""
        try:
            speech = self.tts.synthesize(msg.data)
        except SpeechError as err:
            self.once.warn('tts', f'cannot say {msg.data[:40]!r}: {err}')
            return
        self.once.clear('tts')
        self.play(speech, 0, None, Say.Goal.NORMAL_PRIORITY, -1)

    def on_goal(self, goal: Say.Goal) -> GoalResponse:
        with self.lock:
            playing = self.current
        if playing is not None and goal.priority < playing['priority']:
            self.get_logger().info(f'rejecting a Say goal of priority {goal.priority}: one of '
                                   f'{playing["priority"]} is playing')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def on_cancel(self, goal_handle) -> CancelResponse:
        return CancelResponse.ACCEPT      # execute() stops it once the goal is CANCELING

    def execute(self, goal_handle) -> Say.Result:
        """Say the goal's text or audio; returns when it has played, was canceled or interrupted.

        It blocks while the utterance plays (this node spins on threads of its own): rclpy's
        executor resumes an awaiting coroutine on every spin, a busy loop.
        """
        goal = goal_handle.request
        result = Say.Result()
        try:
            speech = self.tts.synthesize(goal.text) if goal.text.strip() else self._audio_goal(goal.audio)
        except (SpeechError, AudioFormatError) as err:
            result.error_code = Say.Result.ROS_EBADMSG if isinstance(err, AudioFormatError) or \
                not goal.text.strip() else Say.Result.ROS_EOTHER
            result.error_msg = str(err)
            goal_handle.abort()
            return result
        if goal.seed >= 0 and self.gestures == 'stream':
            self._set_seed(int(goal.seed))
        utterance = self.play(speech, to_ns(goal.start_stamp), goal_handle, goal.priority, goal.seed)
        player = utterance['player']
        polls = 0
        while not player.join(0.01):
            if goal_handle.is_cancel_requested:
                self.interrupt(utterance, 'canceled')
            polls += 1
            if polls % 10 == 0:      # feedback every 100 ms
                played = player.playout.played_seconds
                goal_handle.publish_feedback(Say.Feedback(
                    played_seconds=played, total_seconds=speech.duration, word=speech.word_at(played)))
        playout = player.playout
        result.started = time_msg(playout.started_ns)
        result.played_seconds = playout.played_seconds
        result.total_seconds = speech.duration
        result.error_msg = utterance.get('note', '')
        ended = utterance.get('ended')
        if ended == 'canceled':
            result.error_code, result.error_msg = Say.Result.ROS_ECANCELED, 'canceled by the caller'
            goal_handle.canceled()
        elif ended == 'interrupted':
            result.error_code = Say.Result.ROS_EINTR
            result.error_msg = 'interrupted by a newer utterance of at least its priority'
            goal_handle.abort()
        elif playout.outcome != 'completed':
            result.error_code, result.error_msg = Say.Result.ROS_EOTHER, f'playback {playout.outcome}'
            goal_handle.abort()
        else:
            goal_handle.succeed()
        return result

    def _audio_goal(self, audio: AudioChunk) -> Speech:
        if not len(audio.data):
            raise SpeechError('nothing to say: the goal has neither text nor audio')
        chunk = decode_chunk(audio)
        return Speech(chunk.samples.astype(np.float32), chunk.format.sample_rate)

    def _set_seed(self, seed: int) -> None:
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        if not self.seed_client.service_is_ready():
            self.once.warn('seed', 'cannot set the gesture seed: gesture_node/set_parameters is not there')
            return
        value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=seed)
        done = threading.Event()
        self.seed_client.call_async(SetParameters.Request(
            parameters=[Parameter(name='seed', value=value)])).add_done_callback(lambda _: done.set())
        if not done.wait(2.0):
            self.once.warn('seed', 'gesture_node did not answer the seed request within 2 s')

    # -- playing -------------------------------------------------------------------------------
    def play(self, speech: Speech, start_ns: int, goal_handle, priority: int, seed: int) -> dict:
        """Stop what plays (barge-in) and start `speech`; its first sample sounds at start_ns.

        With `gestures: utterance` the sound starts once gesture_node has had time to generate
        the utterance's motion and send it stamped to start with it (`generation_budget`).
        """
        with self.lock:
            playing = self.current
        if playing is not None:
            self.interrupt(playing, 'interrupted')
        with self.lock:
            self.utterances += 1
            utterance = {'goal': goal_handle, 'priority': priority,
                         'name': f'utterance-{self.utterances:04d}'}
        now = self.now_ns()
        if self.gestures == 'utterance':
            latency, publish = 0.0, None
            stamp = max(start_ns, now + round(self.generation_budget(speech.duration) * 1e9))
            late, why = stamp - start_ns, 'the gestures need'
        else:
            latency = self.latency()
            stamp = max(now, start_ns - round(latency * 1e9)) if start_ns else now
            late, why = stamp + round(latency * 1e9) - start_ns, f'the latency is {latency} s'

            def publish(samples, stamp_ns, last):
                self._stream(samples, stamp_ns, speech.sample_rate, last)
        if start_ns and late > 1_000_000:
            utterance['note'] = f'started {late / 1e6:.0f} ms after start_stamp: {why} more'
        with self.lock:
            utterance['player'] = UtterancePlayer(
                speech, self.new_sink(), utterance['name'], publish, self.now_ns, stamp, latency,
                output_latency=self.get_parameter('output_latency').value)
            self.current = utterance
        if self.gestures == 'utterance':
            self._ask_for_gestures(speech, stamp, seed, utterance)
        threading.Thread(target=self._run, args=(utterance,), daemon=True).start()
        return utterance

    def generation_budget(self, duration: float) -> float:
        """Seconds from asking for an utterance's gestures to its sound.

        gesture_node's lead, and GENERATION_FACTOR x the time per second of speech it took lately.
        """
        return GESTURE_LEAD_S + GENERATION_FACTOR * (GENERATION_FIXED_S + self.generation_rate * duration)

    def _ask_for_gestures(self, speech: Speech, start_ns: int, seed: int, utterance: dict) -> None:
        """gesture_node/generate_gesture for the whole utterance, to play from `start_ns`.

        The sound does not wait for the answer: it starts at start_ns (a late answer means
        gesture_node skipped the frames it could no longer play on time, and says so).
        """
        client = self.generate_client
        if not client.service_is_ready():
            gesture = self.get_parameter('gesture_node').value
            self.once.warn('no-gestures', f'{gesture}/generate_gesture is not there (is gesture_node '
                                          f'running?): speaking without gestures')
            utterance['note'] = 'spoken without gestures: gesture_node is not running'
            return
        audio = AudioChunk(sample_rate=speech.sample_rate, channels=1, encoding=AudioChunk.ENCODING_S16LE,
                           data=encode_pcm(speech.samples, 'S16LE'))
        request = GenerateGesture.Request(audio=audio, seed=int(seed), publish=True,
                                          start_stamp=time_msg(start_ns))
        asked = self.now_ns()

        def answered(future) -> None:
            response = future.result()
            # (what counts is when the trajectory was planned, its stamp: the sound does not
            # wait for the answer)
            planned = to_ns(response.trajectory.header.stamp) if response is not None else 0
            took = (planned if asked < planned else self.now_ns()) - asked
            self.generate_ms = took / 1e6
            # (up at once when it took longer, down a fifth of the way when it was quicker)
            rate = max(0.0, took / 1e9 - GENERATION_FIXED_S) / max(speech.duration, 0.1)
            self.generation_rate = max(rate, 0.8 * self.generation_rate + 0.2 * rate)
            if utterance.get('ended'):        # stopped meanwhile: its motion must stop too
                self._stop_gestures(self.now_ns(), utterance['ended'])
            if response is None or not response.success:
                message = response.message if response is not None else 'no answer'
                self.once.warn('gestures-failed', f'gesture_node could not make gestures: {message}')
                utterance['note'] = f'spoken without gestures: {message}'
                return
            self.once.clear('no-gestures', 'gestures-failed')
            if 'skipped' in response.message:
                utterance['note'] = 'gestures late: ' + response.message.split('; ', 1)[1]

        client.call_async(request).add_done_callback(answered)

    def _run(self, utterance: dict) -> None:
        utterance['player'].run()
        with self.lock:
            if self.current is utterance:
                self.current = None

    def interrupt(self, utterance: dict, why: str) -> None:
        """Stop `utterance` now and glide the arm to rest.

        Not with self.lock held: it waits for the player to fall silent, which the diagnostics
        and the action must not wait for.
        """
        player = utterance['player']
        with self.lock:
            if utterance.get('ended') or player.done.is_set():
                return
            utterance['ended'] = why
        player.stop()
        player.silent.wait(1.0)      # not the sink's closing (a WAV written, its first import)
        p = player.playout
        # everything streamed of it is stamped before this: gesture_node drops it
        end = p.stamp_ns_of(p.streamed_samples)
        self._stop_gestures(max(end, p.stamp_ns + 1), why)
        if self.gestures == 'stream':
            # its audio stream ends here (the mark alone), so that the next utterance starts
            # a stream of its own rather than a gap in this one
            self._stream(np.zeros(0, np.float32), end, player.speech.sample_rate, last=True)
        self.get_logger().info(f'{player.name} {why} after {p.played_seconds:.2f} s')

    def _stop_gestures(self, before_ns: int, why: str) -> None:
        self.stop_pub.publish(Header(stamp=time_msg(before_ns), frame_id=f'speech_node {why}'))

    def _stream(self, samples: np.ndarray, stamp_ns: int, sample_rate: int, last: bool) -> None:
        # the last chunk ends the stream: prosody_node and gesture_node emit its tail at once
        # instead of after the audio has stopped for a while (that tail would play late)
        msg = AudioChunk(sample_rate=sample_rate, channels=1, encoding=AudioChunk.ENCODING_S16LE,
                         data=encode_pcm(samples, 'S16LE'), end_of_stream=last)
        msg.header.stamp = time_msg(stamp_ns)
        msg.header.frame_id = 'speech_node'
        self.audio_pub.publish(msg)

    def status(self) -> tuple[str, frozenset, dict]:
        with self.lock:
            speaking = self.current is not None
        values = {'speaking': speaking, 'utterances': self.utterances, 'gestures': self.gestures,
                  'gesture_generation_ms': round(self.generate_ms, 1),
                  'playback': self.get_parameter('playback').value,
                  **({'latency_s': self.latency()} if self.gestures == 'stream' else {}),
                  **{f'count {cause}': n for cause, n in sorted(self.once.counts.items())}}
        return 'espeak-ng', frozenset({'tts'}), values


def main(args=None) -> None:
    spin_node(SpeechNode, args, 'speech_node')


if __name__ == '__main__':
    main()
