"""prosody_node: audio chunks in, 20 fps Prosody out, stamped on the audio clock.

Subscribes to the robot's own speech on `robot_speech` (SensorData QoS, overridable) as the
`audio_message` parameter says: cospeech_ros_msgs/AudioChunk, ros-drivers audio_common's
AudioDataStamped (with its AudioInfo on `robot_speech_info`) or mgonzs13's audio_common
AudioStamped (ros/audio.py decodes all three). Runs the streaming extractor and publishes every
frame once, in order, with sequence numbers. An AudioChunk marked end_of_stream (speech_node
marks an utterance's last; an empty one may carry the mark alone), audio that stops for
IDLE_FLUSH_S, a gap or jump in the stamps, or a change of format ends the stream: its last frames
are published at once, the last of them marked end_of_stream, and the next audio starts a new
stream at seq 0. Each cause is logged once, and is on /diagnostics (WARN for unusable input,
ERROR while Praat cannot analyse it).

A managed node (ros/lifecycle.py): configure checks the audio message type (its package must be
installed) and creates the Prosody publisher; activate subscribes to the audio; deactivate ends
the stream in progress (its last frames published, marked end_of_stream) and unsubscribes.
"""

from __future__ import annotations

import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions

from cospeech_ros.features.audio import AudioFormatError
from cospeech_ros.features.prosody import ProsodyError, ProsodyFrames
from cospeech_ros.features.streaming import StreamingProsodyExtractor
from cospeech_ros.ros.audio import (
    DecodedChunk,
    audio_message_type,
    decode_audio_data,
    decode_audio_stamped,
    decode_chunk,
    format_from_audio_info,
)
from cospeech_ros.ros.lifecycle import ManagedNode
from cospeech_ros.ros.node_tools import spin_node
from cospeech_ros.ros.stamps import time_msg
from cospeech_ros.timebase import FRAME_PERIOD
from cospeech_ros_msgs.msg import Prosody

PROSODY_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
# SensorData QoS (best effort, volatile) with a deeper queue than its default 5: at 50 chunks/s
# a busy executor would otherwise drop audio, and every lost chunk is a gap in the prosody. 500
# chunks hold 10 s of 20 ms chunks (under 1 MB): a node held up that long catches up instead.
AUDIO_QOS = QoSProfile(depth=500, reliability=qos_profile_sensor_data.reliability,
                       durability=qos_profile_sensor_data.durability,
                       history=qos_profile_sensor_data.history)
LONGEST_CHUNK_S = 30.0
# A source that stops publishing (TTS at the end of a sentence) ends its stream after this long;
# a microphone never stops. Shorter cuts streams when the publisher stalls for a moment: with
# 0.5 s, one of the two cores kept busy split a stream in about one integration run in five
# (bench/ros_tests_under_load.py); gesture_node's rest_after (1 s of no voice) hides the wait.
IDLE_FLUSH_S = 0.9    # (on two ticks 0.1 s apart: about 1 s)


class ProsodyNode(ManagedNode):
    def __init__(self, **kwargs) -> None:
        super().__init__('prosody_node', **kwargs)
        self.extractor: StreamingProsodyExtractor | None = None
        self.stream = None              # (format, first stamp ns, next expected stamp ns, frame_id)
        self.last_frame: Prosody | None = None   # this stream's last published frame
        self.seq = 0
        self.published = 0
        self.streams = 0
        self.audio_message = self.get_parameter('audio_message').value
        self.audio_sub = None
        self.audio_info = None
        self.publisher = None
        self.add_on_set_parameters_callback(self._on_parameters)
        # When the audio stops, the last `lookahead` of it is still waiting for more: flush it.
        # Idle counts from the end of the last chunk's processing, so that our own stall (a long
        # chunk, a busy CPU) with chunks still queued does not cut a stream in two.
        self.last_chunk_wall = 0.0
        self.idle_ticks = False          # the last idle check found the audio stopped

    # -- lifecycle -----------------------------------------------------------------------------
    def configure(self) -> None:
        self.message_type = audio_message_type(self.audio_message)     # ValueError: what to install
        self.publisher = self.made(self.create_lifecycle_publisher(Prosody, 'prosody', PROSODY_QOS))

    def activate(self) -> None:
        callback = {'AudioChunk': self.on_chunk, 'AudioDataStamped': self.on_audio_data_stamped,
                    'AudioStamped': self.on_audio_stamped}[self.audio_message]
        self.audio_sub = self.live(self.create_subscription(
            self.message_type, 'robot_speech', callback, AUDIO_QOS,
            qos_overriding_options=QoSOverridingOptions.with_default_policies()))
        if self.audio_message == 'AudioDataStamped':
            from audio_common_msgs.msg import AudioInfo
            self.live(self.create_subscription(AudioInfo, 'robot_speech_info',
                                               lambda msg: setattr(self, 'audio_info', msg), 10))
        self.live(self.create_timer(0.1, self._flush_when_idle))     # each wake costs executor time
        self.get_logger().info(f'{self.audio_message} on {self.audio_sub.topic_name}, Prosody on '
                               f'{self.publisher.topic_name}')

    def deactivate(self) -> None:
        self.end_stream('deactivated')
        self.audio_sub = None

    def cleanup(self) -> None:
        self.publisher = None

    def _on_parameters(self, params):
        for p in params:
            if p.name in ('lookahead', 'context', 'hop_frames') and self.stream is not None:
                # a new setting takes effect with the next stream
                self.get_logger().info(f'{p.name} = {p.value}: applies from the next audio stream')
        return SetParametersResult(successful=True)

    # -- input ---------------------------------------------------------------------------------
    def on_chunk(self, msg) -> None:
        if msg.end_of_stream and not len(msg.data):
            self.end_stream('end of stream')
            return
        self._decoded(msg, decode_chunk)
        if msg.end_of_stream:
            self.end_stream('end of stream')

    def on_audio_stamped(self, msg) -> None:
        self._decoded(msg, decode_audio_stamped)

    def on_audio_data_stamped(self, msg) -> None:
        if self.audio_info is None:
            self.once.warn('no-info', 'AudioDataStamped without an AudioInfo on robot_speech_info '
                                      'yet: waiting for it (remap it to the capture node\'s audio_info)')
            return
        self._decoded(msg, lambda m: decode_audio_data(m, format_from_audio_info(self.audio_info)))

    def _decoded(self, msg, decode) -> None:
        try:
            chunk = decode(msg)
        except AudioFormatError as err:
            self.once.warn(f'format:{err}', f'dropping {self.audio_message}: {err}')
            self.end_stream('unusable audio')
            return
        self.feed(chunk, msg.header.frame_id)

    def status(self) -> tuple[str, frozenset, dict]:
        # audio_publishers: the publishers this subscription has matched (0: nothing can reach
        # it yet, e.g. a QoS or type mismatch, or a source that has not started)
        values = {'audio_message': self.audio_message,
                  'audio_publishers': self.audio_sub.get_publisher_count(),
                  'streaming': self.stream is not None,
                  'streams': self.streams, 'frames_published': self.published,
                  **{f'count {cause}': n for cause, n in sorted(self.once.counts.items())}}
        return self.audio_message, frozenset({'praat'}), values

    def feed(self, chunk: DecodedChunk, frame_id: str) -> None:
        if not len(chunk.samples):
            self.once.warn('empty', 'ignoring empty audio chunks')
            return
        self.once.clear('empty', 'no-info', *(c for c in self.once.active if c.startswith('format:')))
        if chunk.duration_ns > LONGEST_CHUNK_S * 1e9:
            self.once.warn('long', f'a {chunk.duration_ns / 1e9:.1f} s chunk: processing it, but '
                                   f'prosody comes only after all of it arrives')
        if self.stream is not None:
            fmt, _, expected, _ = self.stream
            jump = abs(chunk.stamp_ns - expected) / 1e9
            if fmt != chunk.format:
                self.once.warn('format-change', f'audio format changed to {chunk.format}: new stream')
                self.end_stream('format change')
            elif jump > self.get_parameter('max_stamp_jump').value:
                kind = 'gap' if chunk.stamp_ns > expected else 'stamp jump back'
                self.once.warn(kind, f'audio {kind} of {jump:.3f} s: new stream')
                self.end_stream(kind)
        if self.stream is None:
            self.start_stream(chunk, frame_id)
        fmt, first, expected, fid = self.stream
        self.stream = (fmt, first, expected + chunk.duration_ns, fid)
        try:
            self.publish(self.extractor.push(chunk.samples))
        except ProsodyError as err:
            self.analysis_failed(err)
        else:
            self.once.clear('praat')
        self.last_chunk_wall = time.monotonic()

    def _flush_when_idle(self) -> None:
        # On two ticks in a row: after this node itself stalled (a busy computer), the first tick
        # can come before the chunks queued meanwhile, and the stream goes on.
        idle = max(IDLE_FLUSH_S, 2 * self.get_parameter('lookahead').value)
        stopped = self.stream is not None and time.monotonic() - self.last_chunk_wall > idle
        if stopped and self.idle_ticks:
            self.end_stream('audio stopped')
        self.idle_ticks = stopped and self.stream is not None

    # -- streams -------------------------------------------------------------------------------
    def start_stream(self, chunk: DecodedChunk, frame_id: str) -> None:
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        self.extractor = StreamingProsodyExtractor(chunk.format.sample_rate, p('lookahead'),
                                                   p('context'), p('hop_frames'))
        self.stream = (chunk.format, chunk.stamp_ns, chunk.stamp_ns, p('frame_id') or frame_id)
        self.seq = 0
        self.last_frame = None
        self.streams += 1
        self.get_logger().debug(f'new audio stream at {chunk.stamp_ns / 1e9:.3f} s, {chunk.format}')

    def end_stream(self, reason: str) -> None:
        if self.stream is None:
            return
        try:
            frames = self.extractor.flush()
        except ProsodyError as err:
            self.analysis_failed(err)
            return
        if len(frames):
            self.publish(frames, end_of_stream=True)
        elif self.last_frame is not None:     # every frame had left: the last one again, marked
            self.last_frame.end_of_stream = True
            self.publisher.publish(self.last_frame)
        self.get_logger().debug(f'audio stream ended ({reason}) after {self.seq} frames')
        self.stream = None
        self.extractor = None

    def analysis_failed(self, err: ProsodyError) -> None:
        """Praat could not analyse this audio: end the stream without its frames.

        All-zero features would read as silence; say why, and start afresh with the next chunk.
        """
        self.once.warn('praat', f'{err}: ending the stream')
        self.stream = None
        self.extractor = None

    def publish(self, frames: ProsodyFrames, end_of_stream: bool = False) -> None:
        """Publish `frames`; with `end_of_stream` the last of them is the stream's last."""
        _, first, _, frame_id = self.stream
        for i in range(len(frames)):
            msg = Prosody()
            centre = first + round((self.seq + 0.5) * FRAME_PERIOD * 1e9)
            msg.header.stamp = time_msg(centre)
            msg.header.frame_id = frame_id
            msg.seq = self.seq
            msg.f0 = float(frames.f0[i])
            msg.intensity = float(frames.intensity[i])
            msg.voiced = bool(frames.voiced[i])
            msg.features = np.asarray(frames.features[i], dtype=np.float32)
            msg.end_of_stream = end_of_stream and i == len(frames) - 1
            self.publisher.publish(msg)
            self.last_frame = msg
            self.seq += 1
            self.published += 1


def main(args=None) -> None:
    spin_node(ProsodyNode, args, 'prosody_node')


if __name__ == '__main__':
    main()
