"""Known-answer metrics: possible only on the synthetic benchmark, whose truth is known.

For each test utterance the corpus holds K independent ground-truth motions (truth/<ID>.npz)
and the phrases, modes and strokes drawn for them (truth/meta.json). A model's samples for the
same speech are measured with the same detectors as the truth's, so the detectors' own errors
cancel out of the comparison; the detectors' accuracy on the annotated truth is reported too.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.prosody import ProsodyFrames, extract_prosody
from cospeech_ros.motion.skeleton import JOINT_NAMES, as_joints
from cospeech_ros.timebase import FRAME_PERIOD
from cospeech_ros_training.evaluation.metrics import average_pairwise_distance, beat_consistency, motion_beats
from cospeech_ros_training.synth import gestures

HANDS = {'right': JOINT_NAMES.index('RightHand'), 'left': JOINT_NAMES.index('LeftHand')}
RAISED_ABOVE_REST_CM = 8.0      # a hand whose median height is this far above rest is gesturing


@dataclass
class TruthTake:
    name: str
    prosody: ProsodyFrames
    phrases: list[dict]            # speech-determined, the same in every sample
    modes: list[list[str]]         # per sample, per phrase
    samples: np.ndarray            # (K, T, 33)


def load_truth(corpus: str | Path, names: list[str]) -> list[TruthTake]:
    corpus = Path(corpus)
    meta_path = corpus / 'truth' / 'meta.json'
    if not meta_path.is_file():
        raise ValueError(f'{corpus} has no truth/meta.json: known-answer metrics need a corpus '
                         f'made by cospeech-synth-corpus')
    meta = {u['take']: u for u in json.loads(meta_path.read_text())['utterances']}
    takes = []
    for name in names:
        if name not in meta:
            continue
        entry = meta[name]
        samples = np.load(corpus / 'truth' / f'{name}.npz')['samples']
        prosody = extract_prosody(read_wav(corpus / 'speech' / f'audio{name}.wav'))
        takes.append(TruthTake(name, prosody, entry['samples'][0]['phrases'],
                               [[p['mode'] for p in s['phrases']] for s in entry['samples']],
                               samples))
    return takes


def detect_modes(poses: np.ndarray, phrases: list[dict]) -> list[str]:
    """Right / left / both / none per phrase, from which hands are raised above rest."""
    joints = as_joints(poses)
    modes = []
    for phrase in phrases:
        first = int((phrase['start'] + 0.2) / FRAME_PERIOD)
        last = max(first + 1, int(phrase['end'] / FRAME_PERIOD))
        raised = {hand: float(np.median(joints[first:last, j, 1])) >
                  gestures.REST[hand][1] + RAISED_ABOVE_REST_CM for hand, j in HANDS.items()}
        modes.append('both' if all(raised.values()) else 'right' if raised['right']
                     else 'left' if raised['left'] else 'none')
    return modes


def frame_labels(take: TruthTake, frames: int) -> np.ndarray:
    """Per frame of the take's recorded motion (truth sample 0): its phrase's mode, or 'pause'."""
    labels = np.full(frames, 'pause', dtype=object)
    for phrase, mode in zip(take.phrases, take.modes[0]):
        labels[int(phrase['start'] / FRAME_PERIOD):int(phrase['end'] / FRAME_PERIOD)] = mode
    return labels


def mode_shares(modes: list[str]) -> dict[str, float]:
    return {m: (modes.count(m) / len(modes) if modes else 0.0) for m in gestures.MODES}


def _phrase_rows(poses: np.ndarray, take: TruthTake) -> tuple[list, list]:
    """(semitones, raised-hand height, mode) per phrase and (dB, stroke size) per peak.

    Semitones above 150 Hz; the mode as detect_modes finds it.
    """
    joints = as_joints(poses)
    heights, strokes = [], []
    for phrase, mode in zip(take.phrases, detect_modes(poses, take.phrases)):
        if mode == 'none' or phrase['f0'] <= 0:
            continue
        hands = [HANDS[h] for h in gestures.HANDS_OF_MODE[mode]]
        first = int((phrase['start'] + 0.2) / FRAME_PERIOD)
        last = max(first + 1, int(phrase['end'] / FRAME_PERIOD))
        heights.append((12 * np.log2(phrase['f0'] / 150.0),
                        float(np.median(joints[first:last][:, hands, 1])), mode))
        p = gestures.Phrase(phrase['start'], phrase['end'], phrase['f0'])
        for t, db in gestures.find_peaks(take.prosody, p):
            k = int(t / FRAME_PERIOD)
            before = joints[max(0, k - 6):max(1, k - 2)][:, hands, 1]
            around = joints[max(0, k - 2):k + 4][:, hands, 1]
            if len(before) and len(around):
                strokes.append((db, float(np.mean(before.max(0) - around.min(0)))))
    return heights, strokes


def slope(rows: list[tuple[float, float]]) -> float:
    if len(rows) < 3:
        return float('nan')
    x, y = np.array(rows).T
    return float(np.polyfit(x, y, 1)[0])


def within_mode_slope(rows: list[tuple[float, float, str]]) -> float:
    """The slope of y on x fitted within each mode (one intercept per mode, one common slope).

    The truth's hold height follows f0 in every mode alike, and its mode does not depend on f0.
    A model that picks its mode by f0 (both hands for low phrases, the right hand higher for
    high ones) has a pooled slope without its raised hands following f0 at all; within each
    mode it has none.
    """
    by_mode: dict[str, list[tuple[float, float]]] = {}
    for x, y, mode in rows:
        by_mode.setdefault(mode, []).append((x, y))
    centred = [np.array(r) - np.mean(r, axis=0) for r in by_mode.values() if len(r) >= 2]
    if sum(len(c) for c in centred) < 3:
        return float('nan')
    x, y = np.concatenate(centred).T
    return float(np.sum(x * y) / np.sum(x * x)) if np.any(x) else float('nan')


def sample_metrics(takes: list[TruthTake], samples: dict[str, np.ndarray]) -> dict:
    """Mode shares, APD, slopes and beat consistency of K samples per take ({name: (K, T, 33)})."""
    modes, apd, heights, strokes, bc = [], [], [], [], []
    for take in takes:
        n = min(samples[take.name].shape[1], len(take.prosody))
        for s in samples[take.name][:, :n]:
            modes += detect_modes(s, take.phrases)
            h, st = _phrase_rows(s, take)
            heights += h
            strokes += st
            beats = np.array([t for phrase in take.phrases for t, _ in gestures.find_peaks(
                take.prosody, gestures.Phrase(phrase['start'], phrase['end'], phrase['f0']))])
            bc.append(beat_consistency(beats, motion_beats(s)))
        apd.append(average_pairwise_distance(samples[take.name][:, :n]))
    return {'mode_shares': mode_shares(modes), 'apd_cm': float(np.mean(apd)),
            'height_slope_cm_per_semitone': within_mode_slope(heights),
            # the same pooled over the modes, reported beside it: what a mode chosen by f0 adds
            'pooled_height_slope_cm_per_semitone': slope([(x, y) for x, y, _ in heights]),
            # the spread of those heights over phrases and samples: a model whose raised hands
            # all hold at one height has a low slope because its heights do not vary
            'raised_height_sd_cm': float(np.std([h for _, h, _ in heights])) if heights else float('nan'),
            'stroke_slope_cm_per_db': slope(strokes),
            # beside it, the strokes' mean size: a model with no strokes at all has no slope
            'stroke_size_cm': float(np.mean([size for _, size in strokes])) if strokes else float('nan'),
            'beat_consistency': float(np.nanmean(bc)) if bc else float('nan')}


def known_answer_metrics(takes: list[TruthTake], generated: dict[str, np.ndarray]) -> dict:
    """Metrics of K generated samples per take ({name: (K, T, 33)}) next to the truth's."""
    out = {'truth': sample_metrics(takes, {take.name: take.samples for take in takes}),
           'model': sample_metrics(takes, generated)}
    truth, model = out['truth']['mode_shares'], out['model']['mode_shares']
    out['mode_total_variation'] = 0.5 * sum(abs(truth[m] - model[m]) for m in gestures.MODES)
    annotated = [m for take in takes for sample in take.modes for m in sample]
    detected = [m for take in takes for s in take.samples
                for m in detect_modes(s[:len(take.prosody)], take.phrases)]
    out['detector_accuracy_on_truth'] = float(np.mean([a == d for a, d in zip(annotated, detected)]))
    out['drawn_mode_shares'] = mode_shares(annotated)
    return out
