"""A stochastic procedural gesture model driven by the speech's own prosody.

The ground truth of the benchmark: its conditional distribution of motion given speech is known
by construction, so what a model learns can be measured against it.

* Phrases are the stretches of speech between pauses (>= 250 ms below the silence level). Each
  phrase draws a gesture mode, independently: right hand, left hand, both hands or none, with
  MODE_PROBABILITIES; so a mode can change within an utterance.
* Active hands rise from rest to a hold position before the phrase; the hold height grows with
  the phrase's f0 (HEIGHT_CM_PER_SEMITONE above 150 Hz, cf. the paper's Fig. 8).
* Strokes (a quick down-forward beat and back) land on intensity peaks; their size grows with
  the peak's intensity (SIZE_CM_PER_DB above 65 dB, cf. Fig. 9).
* Hands retract to rest in pauses of 0.5 s or more and at the end; every move is minimum-jerk;
  a little smooth jitter is added everywhere.
* Every call with another seed is an independent draw from the same conditional distribution.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.ndimage
import scipy.signal

from cospeech_ros.features.prosody import ProsodyFrames
from cospeech_ros.timebase import FRAME_PERIOD

MODES = ('right', 'left', 'both', 'none')
MODE_PROBABILITIES = (0.35, 0.25, 0.25, 0.15)
HEIGHT_CM_PER_SEMITONE = 1.2
HEIGHT_LIMIT_CM = 14.0
SIZE_BASE_CM = 6.0
SIZE_CM_PER_DB = 0.45
SIZE_LIMITS_CM = (1.5, 16.0)
STROKE_PROBABILITY = 0.85
MIN_PAUSE_S = 0.25
RETRACT_PAUSE_S = 0.5
MIN_PHRASE_S = 0.3

# Canonical frame (cm): y up, facing -z, the speaker's right is +x; hips at (0, 60, 0).
REST = {'right': np.array([19.0, 63.0, -8.0]), 'left': np.array([-19.0, 63.0, -8.0])}
HOLD = {'right': np.array([15.0, 92.0, -30.0]), 'left': np.array([-15.0, 92.0, -30.0])}
STROKE_DIRECTION = np.array([0.0, -0.8, -0.6])


@dataclass
class Phrase:
    start: float
    end: float
    f0: float          # median voiced f0 in Hz
    mode: str = 'none'
    height_cm: float = 0.0


@dataclass
class Stroke:
    time: float
    size_cm: float
    intensity_db: float
    hands: tuple[str, ...]


@dataclass
class GestureScript:
    """What was drawn for one motion: the ground-truth annotation of the sample."""

    phrases: list[Phrase]
    strokes: list[Stroke]
    hands: dict[str, np.ndarray] = field(default_factory=dict)   # (T, 3) targets, cm

    def to_json(self) -> dict:
        return {'phrases': [vars(p) for p in self.phrases],
                'strokes': [{**vars(s), 'hands': list(s.hands)} for s in self.strokes]}


def find_phrases(prosody: ProsodyFrames) -> list[Phrase]:
    """Speech stretches separated by pauses of >= MIN_PAUSE_S, from the 20 fps intensity."""
    if not len(prosody):
        return []
    level = max(35.0, float(np.percentile(prosody.intensity, 95)) - 25.0)
    active = prosody.intensity >= level
    gap = round(MIN_PAUSE_S / FRAME_PERIOD)
    active = scipy.ndimage.binary_closing(np.pad(active, gap), np.ones(gap))[gap:-gap]
    phrases = []
    labels, count = scipy.ndimage.label(active)
    for i in range(1, count + 1):
        idx = np.flatnonzero(labels == i)
        start, end = idx[0] * FRAME_PERIOD, (idx[-1] + 1) * FRAME_PERIOD
        if end - start < MIN_PHRASE_S:
            continue
        voiced = prosody.f0[idx][prosody.voiced[idx]]
        phrases.append(Phrase(start, end, float(np.median(voiced)) if len(voiced) else 0.0))
    return phrases


def find_peaks(prosody: ProsodyFrames, phrase: Phrase) -> list[tuple[float, float]]:
    """(time, dB) of intensity peaks inside a phrase (>= 3 dB prominence, >= 0.3 s apart)."""
    first = int(phrase.start / FRAME_PERIOD)
    last = round(phrase.end / FRAME_PERIOD)
    track = scipy.ndimage.uniform_filter1d(prosody.intensity[first:last], 3)
    peaks, _ = scipy.signal.find_peaks(track, prominence=3.0, distance=int(0.3 / FRAME_PERIOD))
    return [((first + p + 0.5) * FRAME_PERIOD, float(prosody.intensity[first + p])) for p in peaks]


def stroke_size(intensity_db: float) -> float:
    return float(np.clip(SIZE_BASE_CM + SIZE_CM_PER_DB * (intensity_db - 65.0), *SIZE_LIMITS_CM))


def hold_height(f0: float) -> float:
    if f0 <= 0:
        return 0.0
    return float(np.clip(HEIGHT_CM_PER_SEMITONE * 12 * np.log2(f0 / 150.0),
                         -HEIGHT_LIMIT_CM, HEIGHT_LIMIT_CM))


def _minimum_jerk(times: np.ndarray, keys: list[tuple[float, np.ndarray]]) -> np.ndarray:
    """Piecewise minimum-jerk (zero velocity and acceleration at every key) through the keys."""
    keys = sorted(keys, key=lambda k: k[0])
    key_t = np.array([k[0] for k in keys])
    key_p = np.array([k[1] for k in keys])
    seg = np.clip(np.searchsorted(key_t, times, side='right') - 1, 0, len(keys) - 1)
    nxt = np.minimum(seg + 1, len(keys) - 1)
    span = np.maximum(key_t[nxt] - key_t[seg], 1e-9)
    tau = np.clip((times - key_t[seg]) / span, 0.0, 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    return key_p[seg] + (key_p[nxt] - key_p[seg]) * s[:, None]


HANDS_OF_MODE = {'right': ('right',), 'left': ('left',), 'both': ('right', 'left'), 'none': ()}


def draw_script(prosody: ProsodyFrames, duration: float, fps: float,
                rng: np.random.Generator) -> GestureScript:
    """One sample of the gesture model for an utterance: hand targets at `fps` and annotations."""
    phrases = find_phrases(prosody)
    for phrase in phrases:
        phrase.mode = MODES[rng.choice(len(MODES), p=MODE_PROBABILITIES)]
        phrase.height_cm = hold_height(phrase.f0)
    strokes: list[Stroke] = []
    keys = {hand: [(0.0, REST[hand])] for hand in REST}
    for i, phrase in enumerate(phrases):
        hands = HANDS_OF_MODE[phrase.mode]
        for hand in hands:
            hold = HOLD[hand] + [rng.uniform(-3, 3), phrase.height_cm + rng.uniform(-2, 2),
                                 rng.uniform(-3, 3)]
            prep = max(keys[hand][-1][0] + 0.05, phrase.start - 0.35)
            keys[hand].append((prep, keys[hand][-1][1]))
            keys[hand].append((max(prep + 0.15, phrase.start), hold))
        for peak_t, peak_db in find_peaks(prosody, phrase):
            if not hands or rng.uniform() > STROKE_PROBABILITY:
                continue
            size = stroke_size(peak_db) * float(np.exp(rng.normal(0.0, 0.15)))
            t = peak_t + rng.normal(0.0, 0.03)
            strokes.append(Stroke(t, size, peak_db, hands))
            for hand in hands:
                hold = keys[hand][-1][1]      # every phrase key so far ends at the hold
                keys[hand].append((max(keys[hand][-1][0], t - 0.15), hold))
                keys[hand].append((max(keys[hand][-1][0] + 0.05, t), hold + size * STROKE_DIRECTION))
                keys[hand].append((keys[hand][-1][0] + 0.25, hold))
        nxt = phrases[i + 1] if i + 1 < len(phrases) else None
        for hand in hands:
            stays = (nxt is not None and nxt.start - phrase.end < RETRACT_PAUSE_S
                     and hand in HANDS_OF_MODE[nxt.mode])
            if not stays:
                end = max(keys[hand][-1][0] + 0.05, phrase.end)
                keys[hand].append((end, keys[hand][-1][1]))
                keys[hand].append((end + 0.5, REST[hand]))
    script = GestureScript(phrases, strokes)
    times = np.arange(round(duration * fps)) / fps
    for hand in REST:
        path = _minimum_jerk(times, keys[hand])
        jitter = scipy.ndimage.gaussian_filter1d(rng.normal(0, 1, path.shape), fps / 4, axis=0)
        script.hands[hand] = path + jitter * 0.6 / max(jitter.std(), 1e-9)
    return script
