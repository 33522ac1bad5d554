"""Samples -> AudioChunk messages on the audio clock, published as a microphone or a TTS does.

The one way the demo, the tests and the benchmarks stream speech to prosody_node: `audio_chunks`
cuts and stamps (a chunk's stamp is its first sample's time, so stamps follow the audio even
when it is played faster than real time), `publish_paced` sends each chunk once its last sample
would have been captured, against one start time (sleeping per chunk would drift).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from cospeech_ros.features.audio import encode_pcm
from cospeech_ros.ros.stamps import NS_PER_S, time_msg
from cospeech_ros_msgs.msg import AudioChunk


def audio_chunks(samples: np.ndarray, sample_rate: int, start_ns: int, chunk: int,
                 encoding: str = 'S16LE', loop: bool = False,
                 end_of_stream: bool = False) -> Iterator[tuple[int, AudioChunk]]:
    """(samples sent so far, message) for consecutive `chunk`-sample pieces of `samples`.

    `samples` is (n,) or (n, channels), interleaved on the wire; with `loop` it repeats for ever.
    `end_of_stream` marks the last piece as the stream's end (an utterance, as speech_node sends
    it); without it the stream ends when the audio stops, as a microphone's does.
    """
    samples = np.asarray(samples)
    channels = 1 if samples.ndim == 1 else samples.shape[1]
    sent = 0
    while True:
        for i in range(0, len(samples), chunk):
            part = samples[i:i + chunk]
            msg = AudioChunk(sample_rate=sample_rate, channels=channels, encoding=encoding,
                             data=encode_pcm(part.reshape(-1), encoding),
                             end_of_stream=end_of_stream and not loop and i + chunk >= len(samples))
            msg.header.stamp = time_msg(start_ns + round(sent * NS_PER_S / sample_rate))
            sent += len(part)
            yield sent, msg
        if not loop:
            return


def publish_paced(publish: Callable[[AudioChunk], None], chunks: Iterable[tuple[int, AudioChunk]],
                  sample_rate: int, rate: float = 1.0, started: float | None = None,
                  keep_going: Callable[[], bool] = lambda: True) -> float:
    """Publish `chunks` at `rate` x real time, each when its last sample is captured.

    Returns the monotonic time the pacing was measured from (`started`, or now).
    """
    started = time.monotonic() if started is None else started
    for sent, msg in chunks:
        if not keep_going():
            break
        delay = started + sent / sample_rate / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        publish(msg)
    return started
