"""How well motion lines up with sound: the offset of each word's gesture from its sound.

For a word starting at audio time a (the TTS's own word timing on the stamps the speech was
streamed with): its sound is the time the sample at a was played (the sink's record, per 20 ms
block); its motion is when the pose generated from the audio frame holding a plays on the robot
(SkeletonFrame: header.stamp = when its trajectory point plays, audio_stamp = the frame's
centre), plus a's place in that frame. offset = motion - sound: positive when the gesture lags.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cospeech_ros.speech.playout import Playout
from cospeech_ros.timebase import FRAME_NS


@dataclass(frozen=True)
class WordOffset:
    word: str
    audio_ns: int
    sound_ns: int
    motion_ns: int

    @property
    def offset_s(self) -> float:
        return (self.motion_ns - self.sound_ns) / 1e9


def playout_from_record(record: dict) -> Playout:
    """The Playout a WavSink's <utterance>.json describes."""
    p = Playout(record['stamp_ns'], record['latency_ns'], record['sample_rate'], record['total_samples'])
    p.played_samples = record['played_samples']
    p.played = [tuple(x) for x in record['played']]
    p.outcome = record['outcome']
    return p


def word_offsets(record: dict, skeleton: list[tuple[int, int]]) -> list[WordOffset]:
    """Offsets of the words of one utterance (`record`: its .json) from `skeleton`'s motion.

    `skeleton`: (header.stamp ns, audio_stamp ns) of the SkeletonFrames; words with no frame
    (the last 50 ms, a stopped utterance) are left out.
    """
    playout = playout_from_record(record)
    if not skeleton:
        return []
    plays = np.array([s for s, _ in skeleton], dtype=np.int64)
    audio = np.array([a for _, a in skeleton], dtype=np.int64)
    out = []
    for text, start, _ in record['words']:
        sample = round(start * playout.sample_rate)
        a = playout.stamp_ns_of(sample)
        sound = playout.sample_time_ns(sample)
        i = int(np.argmin(np.abs(audio - a)))
        if sound is None or abs(audio[i] - a) > FRAME_NS // 2:
            continue
        out.append(WordOffset(text, a, sound, int(plays[i] + (a - audio[i]))))
    return out


def offset_summary(offsets: list[WordOffset]) -> dict:
    """|offset| p50 / p95 / max in ms, the mean (signed), and the count."""
    if not offsets:
        return {'words': 0}
    values = np.array([o.offset_s for o in offsets]) * 1e3
    magnitude = np.abs(values)
    return {'words': len(values), 'abs_p50_ms': round(float(np.percentile(magnitude, 50)), 1),
            'abs_p95_ms': round(float(np.percentile(magnitude, 95)), 1),
            'abs_max_ms': round(float(magnitude.max()), 1), 'mean_ms': round(float(values.mean()), 1)}
