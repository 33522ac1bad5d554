"""speech/: espeak-ng with word timing, the play-out schedule and its stop, the word offsets."""

from __future__ import annotations

import json
from itertools import pairwise

import numpy as np
import pytest

from cospeech_ros.speech.playout import NullSink, UtterancePlayer, WavSink
from cospeech_ros.speech.sync import offset_summary, word_offsets
from cospeech_ros.speech.tts import EspeakNG, Speech, SpeechError, Word


def test_espeak_gives_speech_and_the_time_of_every_word():
    speech = EspeakNG('en-us', 150).synthesize('Hello robot, please wave your arms.')
    assert speech.sample_rate == 22050 and speech.samples.dtype == np.float32
    assert 1.0 < speech.duration < 5.0 and np.abs(speech.samples).max() > 0.1
    words = [w.text for w in speech.words]
    assert words == ['Hello', 'robot', 'please', 'wave', 'your', 'arms']
    starts = [w.start for w in speech.words]
    assert starts[0] < 0.05 and all(a < b for a, b in pairwise(starts))
    # a word's samples are sound, not silence: its first 100 ms carry energy
    for w in speech.words:
        part = speech.samples[round(w.start * 22050):round((w.start + 0.1) * 22050)]
        assert np.sqrt(np.mean(part ** 2)) > 0.01, w
    assert speech.word_at(speech.words[3].start + 0.01) == 'wave'


def test_espeak_errors_say_what_to_do():
    with pytest.raises(SpeechError, match='espeak-ng --voices'):
        EspeakNG('no-such-voice')
    with pytest.raises(SpeechError, match='empty'):
        EspeakNG().synthesize('   ')


class FakeClock:
    """A ROS clock the player sleeps on: each wait advances it exactly (no real sleeping)."""

    def __init__(self) -> None:
        self.t = 5_000_000_000

    def now(self) -> int:
        return self.t


def test_each_block_is_streamed_when_spoken_and_played_latency_later(tmp_path, monkeypatch):
    rate = 1000
    speech = Speech(np.linspace(-0.5, 0.5, 1000, dtype=np.float32), rate,
                    (Word('a', 0.0, 0.5), Word('b', 0.5, 1.0)))
    clock = FakeClock()
    streamed = []
    player = UtterancePlayer(speech, WavSink(tmp_path), 'u',
                             lambda s, stamp, last: streamed.append((clock.t, stamp, len(s), last)),
                             clock.now, clock.t, latency=0.3, chunk_s=0.1)
    def advance(seconds):
        clock.t += round(seconds * 1e9)
        return False
    monkeypatch.setattr(player._stop, 'wait', advance)
    start = clock.t
    playout = player.run()
    assert playout.outcome == 'completed' and playout.played_samples == 1000
    # chunk i (100 samples) is stamped with its first sample and sent when its last one exists
    # and only the last is marked as the stream's end
    assert streamed == [(start + (i + 1) * 100_000_000, start + i * 100_000_000, 100, i == 9)
                        for i in range(10)]
    # and played 0.3 s after its stamp
    assert playout.played == [(i * 100, start + i * 100_000_000 + 300_000_000) for i in range(10)]
    assert playout.sample_time_ns(150) == start + 450_000_000
    record = json.loads((tmp_path / 'u.json').read_text())
    assert record['played'] == [list(p) for p in playout.played] and record['words'][1] == ['b', 0.5, 1.0]
    from cospeech_ros.features.audio import read_wav
    assert np.allclose(read_wav(tmp_path / 'u.wav').samples, speech.samples, atol=1e-4)


def test_stop_silences_the_speaker_at_once():
    speech = Speech(np.zeros(22050 * 5, np.float32), 22050)
    import time
    now = lambda: time.monotonic_ns()  # noqa: E731
    player = UtterancePlayer(speech, NullSink(), 'u', lambda s, stamp, last: None, now, now(), latency=0.1)
    player.start()
    from waiting import wait_until
    wait_until(lambda: player.playout.played_seconds >= 0.3, 10, 'a part of the sound played')
    stopped = time.monotonic_ns()
    player.stop()
    assert player.join(1.0)
    p = player.playout
    assert p.outcome == 'stopped' and 0 < p.played_samples < len(speech.samples)
    assert p.played[-1][1] <= stopped           # nothing played after the stop


def test_word_offsets_compare_each_words_sound_with_its_motion():
    stamp, rate = 10 ** 9, 1000
    record = {'stamp_ns': stamp, 'latency_ns': 700_000_000, 'sample_rate': rate, 'total_samples': 2000,
              'played_samples': 2000, 'outcome': 'completed',
              # the sink played 20 ms late from 1 s into the utterance
              'played': [[i * 100, stamp + 700_000_000 + i * 100_000_000 + (20_000_000 if i >= 10 else 0)]
                         for i in range(20)],
              'words': [['one', 0.31, 0.9], ['two', 1.23, 1.9], ['end', 1.99, 2.0]]}
    # frames of 50 ms played exactly at audio + 0.7 s
    skeleton = [(stamp + round((k + 0.5) * 5e7) + 700_000_000, stamp + round((k + 0.5) * 5e7))
                for k in range(39)]
    offsets = word_offsets(record, skeleton)
    assert [o.word for o in offsets] == ['one', 'two']          # no frame holds the last 10 ms
    assert offsets[0].offset_s == pytest.approx(0.0, abs=1e-6)
    assert offsets[1].offset_s == pytest.approx(-0.020, abs=1e-6)   # the sound lagged: negative
    assert offset_summary(offsets)['abs_max_ms'] == 20.0


def test_the_play_loop_is_over_before_the_sink_closes():
    """speech_node stops the gestures once the sound has stopped, not after the WAV is written."""
    import time

    from cospeech_ros.speech.playout import Sink

    class SlowClose(Sink):
        def close(self, playout, speech):
            self.silent_first = player.silent.is_set() and not player.done.is_set()

    sink = SlowClose()
    now = lambda: time.monotonic_ns()  # noqa: E731
    player = UtterancePlayer(Speech(np.zeros(22050, np.float32), 22050), sink, 'u', lambda s, t, last: None,
                             now, now(), latency=0.0)
    player.start()
    player.stop()
    assert player.join(1.0) and sink.silent_first


def test_stopping_an_utterance_leaves_the_node_free_while_its_player_falls_silent(tmp_path):
    """A barge-in waits up to a second for the old utterance's player; holding speech_node's
    lock meanwhile it stalled the diagnostics, the action and every other goal for as long."""
    import os
    import threading

    rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable')
    from ros_env import isolated_ros_env
    from waiting import wait_until

    from cospeech_ros.nodes.speech_node import SpeechNode
    from cospeech_ros.speech.playout import CallbackSink

    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp_path))
    rclpy.init()
    node = None
    try:
        node = SpeechNode(cli_args=['--ros-args', '-p', 'gestures:=stream', '-p', 'latency:=0.0',
                                    '-p', 'playback:=null'])
        node.start()
        writing, release = threading.Event(), threading.Event()

        def stuck_output(samples, rate):         # an audio output that blocks
            writing.set()
            release.wait(10)

        node.new_sink = lambda: CallbackSink(stuck_output)
        utterance = node.play(node.tts.synthesize('Hello there, how are you today?'), 0, None, 128, -1)
        wait_until(writing.is_set, 10, 'the player writing to its output')
        newer = node.tts.synthesize('Wait, one more thing.')
        stopper = threading.Thread(target=node.play, args=(newer, 0, None, 128, -1))   # a barge-in
        stopper.start()
        wait_until(lambda: utterance.get('ended'), 5, 'the stop taken')
        assert node.lock.acquire(timeout=0.5), 'interrupt() held the lock while the player fell silent'
        node.lock.release()
        assert stopper.is_alive(), 'the player fell silent before the lock was tried: nothing shown'
        release.set()
        stopper.join(5)
        node.interrupt(node.current, 'stopped')
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(saved)
