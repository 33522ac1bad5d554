"""The model's liveliness on voices it was not trained on, beside its own test speech and people's.

Three speech sets through the same model (generate_poses, the model's own F, seeded):

* in-domain: the benchmark's test takes, as the training voices spoke them;
* unseen voices: the same sentences (the corpus's meta.json) re-spoken by espeak-ng voices and
  pitches outside the training set's (voices en-us+f1, en-gb+m7, en-029, ja+f4; pitch 5 or 95);
* human: the BEAT take (../shared/data), a person's speech; and, where its word alignment
  (TextGrid) lies beside it, the same take with the frames of its pauses (gaps of 250 ms or more
  between words) made silent, as the benchmark's synthetic pauses are;

and the in-domain takes joined into one stream (as long as a monologue: what the utterance's
length alone does, since one noise vector then lasts the whole stream); each measured by
evaluation/liveliness.py (hand speed, hand-height range, gesturing share), with the benchmark's
truth and the BEAT motion capture beside them, and the ratio to the in-domain figure (target:
within 25 %). `--normalise` also runs every set with the speaker-normalised
input (pitch and energy medians moved to the training speech's); `--silence-gate DB` (one or
more) through the silence gate the nodes offer (`silence_gate_db`; features/silence_gate.py:
frames DB under the voiced median intensity so far read as silence, as the training speech's
pauses are); `--chunk-frames F` (one or more) also with Algorithm 1's noise chunks of F frames
(0 = one noise vector) in place of the model's own F; `--draws N` averages N noise draws per take.

    scripts/env.sh python bench/bench_liveliness.py --corpus out/model/corpus --dataset out/model/data.npz
    scripts/env.sh python bench/bench_liveliness.py --corpus C --dataset D --normalise --json out.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.data.prepare import Take, prepare_take
from cospeech_ros_training.evaluation.liveliness import (
    mean_liveliness,
    speaker_normalised,
    voiced_medians,
)
from cospeech_ros_training.synth.speech import UtteranceSpec, render
from tqdm import tqdm

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.prosody import ENERGY, PITCH, extract_prosody, intensity_db
from cospeech_ros.features.silence_gate import silence_gated
from cospeech_ros.model.generate import MODEL_CHUNK_FRAMES, generate_poses, load_model
from cospeech_ros.timebase import FRAME_PERIOD

UNSEEN = {'en': ['en-us+f1', 'en-gb+m7', 'en-029'], 'ja': ['ja+f4']}
UNSEEN_PITCHES = (5, 95)
REPO = Path(__file__).resolve().parents[1]
BEAT = REPO.parent / 'shared' / 'data' / 'beat_2_scott_0_1_1' / '2_scott_0_1_1.wav'
FIGURES = ('hand_speed_cm_s', 'hand_height_range_cm', 'gesturing_share')
TARGET = 0.25


def unseen_spec(entry: dict, k: int) -> UtteranceSpec:
    u = entry['utterance']
    voices = UNSEEN[u['language']]
    spec = UtteranceSpec(u['language'], u['voice'], tuple(u['phrases']), tuple(u['pauses_ms']),
                         u['pitch'], u['speed'], u['amplitude'])
    return dataclasses.replace(spec, voice=voices[k % len(voices)], pitch=UNSEEN_PITCHES[k % 2])


def aligned_pauses(textgrid: Path, frames: int, min_gap_s: float = 0.25) -> np.ndarray:
    """(frames,) bool: the 20 fps frames whose centre lies in a word gap of `min_gap_s` or more."""
    import parselmouth
    from parselmouth.praat import call

    grid = parselmouth.read(str(textgrid))
    centres = (np.arange(frames) + 0.5) * FRAME_PERIOD
    inside = np.zeros(frames, dtype=bool)
    for i in range(1, call(grid, 'Get number of intervals', 1) + 1):
        start, end = (call(grid, f'Get {edge} time of interval', 1, i) for edge in ('start', 'end'))
        if not call(grid, 'Get label of interval', 1, i).strip() and end - start >= min_gap_s:
            inside |= (centres >= start) & (centres < end)
    return inside


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--corpus', required=True, type=Path, help='the cospeech-synth-corpus folder')
    p.add_argument('--dataset', required=True, type=Path, help='its cospeech-prepare dataset')
    p.add_argument('--model', default='', help='bundle (default: the shipped model)')
    p.add_argument('--beat', type=Path, default=BEAT, help='a human take: WAV with its BVH beside it')
    p.add_argument('--beat-fps', type=float, default=15.0, help="the BVH's true frame rate")
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--normalise', action='store_true', help='also with speaker-normalised input')
    p.add_argument('--silence-gate', type=float, nargs='+', default=[], metavar='DB',
                   help='also with frames DB under the voiced median intensity made silent')
    p.add_argument('--chunk-frames', type=int, nargs='+', default=[], metavar='F',
                   help="also with Algorithm 1's chunks of F frames (0 = one noise vector)")
    p.add_argument('--draws', type=int, default=1, help='noise draws per take, figures averaged')
    p.add_argument('--json', type=Path, help='write the figures here too')
    args = p.parse_args(argv)
    if args.draws < 1 or any(f < 0 for f in args.chunk_frames):
        p.error('--draws needs 1 or more; --chunk-frames needs 0 (one noise vector) or more frames')

    bundle = load_model(args.model or None)
    dataset = Dataset.load(args.dataset)
    meta = {u['take']: u for u in json.loads((args.corpus / 'truth' / 'meta.json').read_text())['utterances']}
    test = [i for i in dataset.indices('test') if dataset.names[i] in meta]
    target = voiced_medians([dataset.features[i] for i in dataset.indices('train')])

    speech: dict[str, list[np.ndarray]] = {'in-domain': [dataset.features[i] for i in test]}
    speech['in-domain, one stream'] = [np.concatenate(speech['in-domain'])]
    with tempfile.TemporaryDirectory() as tmp:
        unseen = []
        for k, i in enumerate(tqdm(test, desc='unseen voices', unit='take')):
            wav = render(unseen_spec(meta[dataset.names[i]], k), Path(tmp) / f'{k}.wav')
            unseen.append(extract_prosody(read_wav(wav)).features)
        speech['unseen voices'] = unseen
    human_features, human_poses, _ = prepare_take(Take('beat', args.beat, args.beat.with_suffix('.bvh'),
                                                       args.beat_fps))
    speech['human (BEAT)'] = [human_features]
    textgrid = args.beat.with_suffix('.TextGrid')
    pauses = aligned_pauses(textgrid, len(human_features)) if textgrid.is_file() else None
    if pauses is not None:
        silent = human_features.copy()
        silent[pauses, ENERGY] = 0.0
        speech['human, pauses silent'] = [silent]
    people = {'in-domain': mean_liveliness([dataset.poses[i] for i in test]),
              'human (BEAT)': mean_liveliness([human_poses])}

    conditioning = {'as spoken': lambda f: f}
    if args.normalise:
        conditioning['speaker-normalised'] = lambda f: speaker_normalised(f, target)
    for db in args.silence_gate:
        conditioning[f'silence gate {db:g} dB'] = lambda f, db=db: silence_gated(f, db)
    schedules = {"model's F": MODEL_CHUNK_FRAMES,
                 **{f'F = {f}' if f else 'one vector': f or None for f in args.chunk_frames}}
    conditioned = {(inputs, name): [condition(f) for f in takes]
                   for inputs, condition in conditioning.items() for name, takes in speech.items()}
    rows = {}
    for noise, chunk_frames in schedules.items():
        for (inputs, name), takes in conditioned.items():
            label = inputs if len(schedules) == 1 else f'{inputs}, {noise}'
            draws = [mean_liveliness([generate_poses(bundle, f, args.seed + draw * len(takes) + k,
                                                     chunk_frames)
                                      for k, f in enumerate(takes)])
                     for draw in range(args.draws)]
            rows[(label, name)] = {k: float(np.mean([d[k] for d in draws])) for k in draws[0]}
            rows[(label, name)]['hand_speed_draw_sd'] = float(np.std(
                [d['hand_speed_cm_s'] for d in draws]))
    results = []
    print(f'model: {bundle.path} ({bundle.description}); {len(test)} test takes; {args.draws} '
          f'draw(s) each; target: within {TARGET:.0%} of the model\'s in-domain figure')
    width = max(20, *(len(inputs) for inputs, _ in rows))
    print(f'{"input":<{width}} {"speech":<21} {"hand cm/s":>10} {"draw sd":>8} {"height cm":>10} '
          f'{"gesturing":>10}   ratios to in-domain (speed / height / gesturing)')
    for (inputs, name), figures in rows.items():
        base = rows[(inputs, 'in-domain')]
        ratios = {k: figures[k] / base[k] if base[k] else float('nan') for k in FIGURES}
        met = all(abs(ratios[k] - 1) <= TARGET for k in ('hand_speed_cm_s', 'gesturing_share'))
        print(f'{inputs:<{width}} {name:<21} {figures["hand_speed_cm_s"]:10.1f} '
              f'{figures["hand_speed_draw_sd"]:8.1f} {figures["hand_height_range_cm"]:10.1f} '
              f'{figures["gesturing_share"]:10.2f}   '
              + ' '.join(f'{ratios[k]:.2f}' for k in FIGURES)
              + ('' if name == 'in-domain' else ('  met' if met else '  missed')))
        results.append({'input': inputs, 'speech': name, **figures, 'ratios': ratios,
                        'target_met': met if name != 'in-domain' else None})
    for name, figures in people.items():
        label = 'truth' if name == 'in-domain' else 'motion capture'
        print(f'{label:<{width}} {name:<21} {figures["hand_speed_cm_s"]:10.1f} {"":8} '
              f'{figures["hand_height_range_cm"]:10.1f} {figures["gesturing_share"]:10.2f}')
        results.append({'input': label, 'speech': name, **figures})
    # what the input looks like: the benchmark's speech falls silent between phrases, a recording
    silent = {name: float(np.mean(np.concatenate([f[:, ENERGY] == 0 for f in takes])))
              for name, takes in speech.items()}
    print('silent frames (energy feature 0, under 20 dB), as spoken: '
          + ', '.join(f'{name} {share:.2f}' for name, share in silent.items()))
    if pauses is not None:
        intensity = intensity_db(human_features)
        voiced = human_features[:, PITCH] > 0
        print(f'human: its aligned pauses are {pauses.mean():.2f} of the frames, at a median '
              f'{np.median(intensity[pauses]):.1f} dB against {np.median(intensity[voiced]):.1f} dB '
              f'voiced; energy feature sd {human_features[:, ENERGY].std():.3f} (in-domain '
              f'{np.concatenate(speech["in-domain"])[:, ENERGY].std():.3f})')
    if args.json:
        args.json.write_text(json.dumps({'model': bundle.path, 'test_takes': len(test), 'rows': results},
                                        indent=1))


if __name__ == '__main__':
    main()
