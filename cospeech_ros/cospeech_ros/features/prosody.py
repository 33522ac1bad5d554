"""The authors' prosodic features (Wu et al. 2021, section 3.2), offline.

Exactly `data_processing/prosodic_feature.py` of the authors' code: Praat (parselmouth) pitch and
intensity with a 5 ms time step and Praat's defaults otherwise (pitch: autocorrelation, 75-600
Hz, 40 ms window; intensity: 100 Hz minimum pitch), sampled every 5 ms from t = 0 while
t < duration - 5 ms, then

    pitch  = max(log(f0 + 1) - 4, 0)          energy = max(log(intensity_dB) - 3, 0)
    d_x[n] = (x[n] - x[n-1]) / 5 ms, d_x[0] = 0 (per millisecond), dd_x = d_(d_x)

and every series is averaged over non-overlapping groups of ten 5 ms samples (20 fps, remainder
dropped). Columns: energy, d_energy, dd_energy, pitch, d_pitch, dd_pitch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import parselmouth

from cospeech_ros.features.audio import Audio

STEP = 0.005                 # s, Praat analysis time step and feature sample spacing
STEP_MS = 5.0                # the derivatives are per millisecond
SAMPLES_PER_FRAME = 10       # 5 ms samples averaged into one 20 fps frame
FEATURE_NAMES = ('energy', 'd_energy', 'dd_energy', 'pitch', 'd_pitch', 'dd_pitch')
FEATURE_COUNT = len(FEATURE_NAMES)
ENERGY = FEATURE_NAMES.index('energy')
PITCH = FEATURE_NAMES.index('pitch')       # 0 exactly where a frame is unvoiced
_EPS = np.finfo(np.float64).eps
# The shortest sound Praat analyses with the defaults the authors use: To Pitch needs 3 periods
# of its 75 Hz floor, To Intensity 6.4 periods of its 100 Hz floor.
PITCH_WINDOW = 3 / 75.0
INTENSITY_WINDOW = 6.4 / 100.0


class ProsodyError(ValueError):
    """Praat failed on audio long enough to analyse."""


@dataclass(frozen=True)
class ProsodyFrames:
    """T frames at 20 fps: the model's features plus the raw prosody they came from."""

    features: np.ndarray    # (T, 6) float64, columns FEATURE_NAMES
    f0: np.ndarray          # (T,) Hz, mean over the frame's voiced 5 ms samples, 0 if none
    intensity: np.ndarray   # (T,) dB, mean over the frame's 5 ms samples
    voiced: np.ndarray      # (T,) bool, at least half of the frame's samples voiced

    def __len__(self) -> int:
        return len(self.features)

    @staticmethod
    def empty() -> ProsodyFrames:
        return ProsodyFrames(np.zeros((0, FEATURE_COUNT)), np.zeros(0), np.zeros(0),
                             np.zeros(0, dtype=bool))

    @staticmethod
    def concatenate(parts: list[ProsodyFrames]) -> ProsodyFrames:
        parts = [p for p in parts if len(p)]
        if not parts:
            return ProsodyFrames.empty()
        return ProsodyFrames(*(np.concatenate([getattr(p, f) for p in parts])
                               for f in ('features', 'f0', 'intensity', 'voiced')))


def intensity_db(features: np.ndarray) -> np.ndarray:
    """(T,) each frame's intensity in dB from its energy feature (log(dB) - 3; 0 reads as 20 dB)."""
    return np.exp(np.asarray(features)[:, ENERGY] + 3.0)


def sample_times(duration: float) -> np.ndarray:
    """The authors' 5 ms sample times for a sound of `duration` seconds."""
    return np.arange(0, duration - STEP, STEP)


def praat_samples(sound: parselmouth.Sound, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f0 (Hz, 0 = unvoiced) and intensity (dB, >= eps) of `sound` at absolute `times`.

    A sound too short for an analysis window has no defined values there: zeros, which is what
    the authors' NaN -> 0 rule gives for undefined samples. Any other Praat failure raises
    ProsodyError: all-zero features would look like silence and hide it.
    """
    f0 = np.zeros(len(times))
    intensity = np.zeros(len(times))
    if len(times):
        pitch = _praat(sound, sound.to_pitch, PITCH_WINDOW, 'pitch')
        if pitch is not None:
            f0 = np.array([pitch.get_value_at_time(t) for t in times])
        analysis = _praat(sound, sound.to_intensity, INTENSITY_WINDOW, 'intensity')
        if analysis is not None:
            intensity = np.array([analysis.get_value(t) for t in times])
    return np.nan_to_num(f0), np.clip(np.nan_to_num(intensity), _EPS, None)


def _praat(sound: parselmouth.Sound, analysis, window: float, what: str):
    """The analysis, None when the sound is shorter than its window, or ProsodyError."""
    try:
        return analysis(time_step=STEP)
    except parselmouth.PraatError as err:
        if sound.get_total_duration() < window * (1 + 1e-9):
            return None
        message = ' '.join(str(err).split())
        raise ProsodyError(f'Praat could not compute the {what} of this audio: {message}') from err


class FeatureAccumulator:
    """5 ms prosody samples in, whole 20 fps frames out.

    Carries the derivative history and the samples of an unfinished frame across calls, so that
    feeding a series in pieces gives exactly the frames of feeding it at once.
    """

    def __init__(self) -> None:
        self._last = None          # (energy, pitch, d_energy, d_pitch) of the previous sample
        self._pending = np.zeros((0, 4))   # f0, intensity, and the two normalised series

    def push(self, f0: np.ndarray, intensity: np.ndarray) -> ProsodyFrames:
        f0 = np.asarray(f0, dtype=np.float64)
        intensity = np.asarray(intensity, dtype=np.float64)
        if not len(f0):
            return ProsodyFrames.empty()
        pitch = np.clip(np.log(f0 + 1.0) - 4.0, 0.0, None)
        energy = np.clip(np.log(intensity) - 3.0, 0.0, None)
        d_energy, dd_energy, d_pitch, dd_pitch = self._derivatives(energy, pitch)
        rows = np.column_stack([energy, d_energy, dd_energy, pitch, d_pitch, dd_pitch, f0,
                                intensity])
        rows = np.concatenate([self._pending, rows]) if len(self._pending) else rows
        whole = len(rows) // SAMPLES_PER_FRAME * SAMPLES_PER_FRAME
        self._pending = rows[whole:]
        groups = rows[:whole].reshape(-1, SAMPLES_PER_FRAME, rows.shape[1])
        voiced_count = (groups[:, :, 6] > 0).sum(axis=1)
        f0_sum = groups[:, :, 6].sum(axis=1)
        return ProsodyFrames(
            features=groups[:, :, :FEATURE_COUNT].mean(axis=1),
            f0=np.divide(f0_sum, voiced_count, out=np.zeros(len(groups)), where=voiced_count > 0),
            intensity=groups[:, :, 7].mean(axis=1),
            voiced=voiced_count * 2 >= SAMPLES_PER_FRAME,
        )

    def _derivatives(self, energy: np.ndarray, pitch: np.ndarray):
        if self._last is None:
            # First sample of the stream: d and dd are 0 (the authors' der[0] = 0).
            last_e, last_p, last_de, last_dp = energy[0], pitch[0], 0.0, 0.0
        else:
            last_e, last_p, last_de, last_dp = self._last
        d_energy = np.diff(energy, prepend=last_e) / STEP_MS
        d_pitch = np.diff(pitch, prepend=last_p) / STEP_MS
        dd_energy = np.diff(d_energy, prepend=last_de) / STEP_MS
        dd_pitch = np.diff(d_pitch, prepend=last_dp) / STEP_MS
        self._last = (energy[-1], pitch[-1], d_energy[-1], d_pitch[-1])
        return d_energy, dd_energy, d_pitch, dd_pitch


def make_sound(samples: np.ndarray, sample_rate: float, start_time: float = 0.0):
    """A parselmouth Sound whose first sample sits at start_time (like a file read by Praat)."""
    return parselmouth.Sound(np.asarray(samples, dtype=np.float64), sampling_frequency=sample_rate,
                             start_time=start_time)


def extract_prosody(audio: Audio) -> ProsodyFrames:
    """The authors' features (and raw f0/intensity) of a whole utterance, 20 fps."""
    if len(audio.samples) < 2:
        return ProsodyFrames.empty()
    sound = make_sound(audio.samples, audio.sample_rate)
    f0, intensity = praat_samples(sound, sample_times(sound.get_total_duration()))
    return FeatureAccumulator().push(f0, intensity)
