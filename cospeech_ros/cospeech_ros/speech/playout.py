"""One utterance through the pipeline: stream it as it is spoken, play it `latency` later.

The speech goes to prosody_node as a TTS or microphone would deliver it (a chunk once its last
sample exists, stamped with its first sample's time on the ROS clock, the last chunk marked as
the stream's end so that the gestures need not wait for the audio to stop), and to the speaker
`latency` seconds after its stamp: gesture_node plays the motion of audio stamped t at t +
latency, so sound and motion line up. One thread walks both schedules; `stop()` ends it within
a millisecond (it waits on an Event, not in sleep), so a barge-in silences the speaker at once.

Sinks are where the sound goes: a WAV file (with the time every block was played), nothing, or
a callable (speech_node's audio_common player topics). The clock is passed in (ROS time in ns).
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cospeech_ros.speech.tts import Speech

NS = 1_000_000_000
# s: gesture_node's latency when speech_node streams beside it (launch speech:=true): the
# pipeline's p99 publication latency (docs/performance.md) and gesture_node's lead_time, with
# room to spare; speech_node assumes it until gesture_node/latency arrives
SPEECH_LATENCY = 0.8


@dataclass
class Playout:
    """What happened to one utterance, filled in while it plays."""

    stamp_ns: int                   # stamp (ROS time) of the first sample streamed
    latency_ns: int                 # its sound is due at stamp + latency
    sample_rate: int
    total_samples: int
    streamed_samples: int = 0
    played_samples: int = 0
    played: list[tuple[int, int]] = field(default_factory=list)   # (first sample, ROS time ns)
    outcome: str = 'playing'        # then completed or stopped

    @property
    def played_seconds(self) -> float:
        return self.played_samples / self.sample_rate

    def stamp_ns_of(self, sample: int) -> int:
        """The stamp of sample `sample` (the audio clock it was streamed on)."""
        return self.stamp_ns + round(sample * NS / self.sample_rate)

    @property
    def started_ns(self) -> int:
        return self.played[0][1] if self.played else 0

    def sample_time_ns(self, sample: int) -> int | None:
        """When sample `sample` sounded: its block's play time plus its place in the block."""
        starts = [first for first, _ in self.played]
        i = int(np.searchsorted(starts, sample, side='right')) - 1
        if i < 0 or sample >= self.played_samples:
            return None
        first, at = self.played[i]
        return at + round((sample - first) * NS / self.sample_rate)


class Sink:
    """Where played samples go. `write` plays them now; `close` ends the utterance."""

    def open(self, name: str, sample_rate: int) -> None:
        pass

    def write(self, samples: np.ndarray) -> None:
        pass

    def close(self, playout: Playout, speech: Speech) -> None:
        pass


class NullSink(Sink):
    """No sound (a machine without a speaker): the play-out is still timed and reported."""


class CallbackSink(Sink):
    """Every block to `play(samples, sample_rate)` (e.g. a publisher to an audio player node)."""

    def __init__(self, play: Callable[[np.ndarray, int], None]) -> None:
        self.play = play
        self.sample_rate = 0

    def open(self, name: str, sample_rate: int) -> None:
        self.sample_rate = sample_rate

    def write(self, samples: np.ndarray) -> None:
        self.play(samples, self.sample_rate)


class WavSink(Sink):
    """<folder>/<name>.wav: what was played; <name>.json: when each block was, and the words."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.blocks: list[np.ndarray] = []
        self.name, self.sample_rate = '', 0

    def open(self, name: str, sample_rate: int) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self.name, self.sample_rate, self.blocks = name, sample_rate, []

    def write(self, samples: np.ndarray) -> None:
        self.blocks.append(np.asarray(samples, dtype=np.float32))

    def close(self, playout: Playout, speech: Speech) -> None:
        from cospeech_ros.features.audio import Audio, write_wav

        played = np.concatenate(self.blocks) if self.blocks else np.zeros(0, np.float32)
        write_wav(self.folder / f'{self.name}.wav', Audio(played.astype(np.float64), self.sample_rate))
        # written whole, then renamed: a reader polling the folder never sees a half-written record
        partial = self.folder / f'.{self.name}.json.partial'
        partial.write_text(json.dumps({
            'sample_rate': self.sample_rate, 'stamp_ns': playout.stamp_ns,
            'latency_ns': playout.latency_ns, 'outcome': playout.outcome,
            'total_samples': playout.total_samples, 'played_samples': playout.played_samples,
            'played': playout.played,
            'words': [[w.text, w.start, w.end] for w in speech.words]}, indent=0))
        partial.replace(self.folder / f'{self.name}.json')


class UtterancePlayer:
    """Stream `speech` to `publish(samples, stamp_ns, last)` and play it to `sink` `latency` later.

    `last` is True for the utterance's last block only (not for the one a stop cuts it at);
    `publish` None: nothing is streamed (the gestures were made for the whole utterance).

    `start_ns`: the ROS time the first sample is stamped with (it sounds at start_ns + latency);
    `output_latency`: seconds the sink itself takes to sound a block (a device buffer, a player
    node), handed over that much earlier. Run it with `run()` (blocking) or `start()`.
    """

    def __init__(self, speech: Speech, sink: Sink, name: str,
                 publish: Callable[[np.ndarray, int, bool], None] | None,
                 now_ns: Callable[[], int], start_ns: int, latency: float, chunk_s: float = 0.02,
                 output_latency: float = 0.0) -> None:
        self.speech, self.sink, self.name, self.publish = speech, sink, name, publish
        self.now_ns = now_ns
        self.chunk = max(1, round(chunk_s * speech.sample_rate))
        self.output_latency_ns = round(output_latency * NS)
        self.playout = Playout(start_ns, round(latency * NS), speech.sample_rate, len(speech.samples))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.silent = threading.Event()     # the play loop has ended (the sink may still be closing)
        self.done = threading.Event()       # and the sink is closed

    def start(self) -> None:
        self._thread = threading.Thread(target=self.run, name=f'utterance {self.name}', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def join(self, timeout: float | None = None) -> bool:
        return self.done.wait(timeout)

    def events(self):
        """(due ns, 'stream' or 'play', first sample) in time order."""
        n, p = len(self.speech.samples), self.playout
        stream = [(p.stamp_ns_of(min(i + self.chunk, n)), 0, 'stream', i) for i in range(0, n, self.chunk)
                  if self.publish is not None]
        play = [(p.stamp_ns_of(i) + p.latency_ns - self.output_latency_ns, 1, 'play', i)
                for i in range(0, n, self.chunk)]
        return [(t, kind, i) for t, _, kind, i in sorted(stream + play)]

    def run(self) -> Playout:
        samples, p = self.speech.samples, self.playout
        self.sink.open(self.name, self.speech.sample_rate)
        try:
            for due, kind, i in self.events():
                wait = (due - self.now_ns()) / NS
                if wait > 0 and self._stop.wait(wait):
                    break
                if self._stop.is_set():
                    break
                block = samples[i:i + self.chunk]
                if kind == 'stream':
                    self.publish(block, p.stamp_ns_of(i), i + len(block) == len(samples))
                    p.streamed_samples = i + len(block)
                else:
                    self.sink.write(block)
                    p.played.append((i, self.now_ns()))
                    p.played_samples = i + len(block)
            p.outcome = 'stopped' if self._stop.is_set() else 'completed'
        finally:
            if p.outcome == 'playing':
                p.outcome = 'failed'
            self.silent.set()
            self.sink.close(p, self.speech)
            self.done.set()
        return p
