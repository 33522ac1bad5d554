"""Quality against lookahead: the streaming pipeline's motion vs the offline motion.

For every take of a corpus, the offline output is the model run once over the whole utterance
(features from `extract_prosody`); the streaming output is what the nodes compute: the audio in
512-sample chunks through `StreamingProsodyExtractor` (its default 0.1 s lookahead) and the
frames through `GestureStreamer` with the gesture node's defaults except `lookahead_frames`.
Both use the same noise sequence (Algorithm 1 per absolute frame, same seed), so every
difference comes from the missing future. Per lookahead (0.1 s prosody + the gesture
lookahead): mean per-joint position error against the offline output (cm, all joints and
hands), and the KDE log-likelihood of the real motion under a density fitted on each output
(the evaluation's Table 3 protocol, one run; the bandwidth that the protocol's search picks
for the offline output is used for every streaming output, so that the scores compare one
estimator on different motions instead of also switching bandwidths). Writes a plot and
recommends the smallest lookahead within 10 % of the offline log-likelihood.

The default corpus is a fresh synthetic one (seed 1, not the training corpus of seed 0):

    scripts/env.sh python bench/bench_lookahead_quality.py --plot docs/figures/lookahead_quality.png
    scripts/env.sh python bench/bench_lookahead_quality.py --corpus my_corpus/ --model my.safetensors
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import report
from cospeech_ros_sim.plotting import pyplot
from cospeech_ros_training.data.prepare import find_corpus_takes, prepare_dataset
from cospeech_ros_training.evaluation.metrics import JOINT_GROUPS, kde_log_likelihood
from live import write_json
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.streaming import DEFAULT_LOOKAHEAD, StreamingProsodyExtractor
from cospeech_ros.model.generate import generate_poses, load_model
from cospeech_ros.motion.skeleton import as_joints
from cospeech_ros.streaming.gesture_stream import GestureStreamer, StreamSettings
from cospeech_ros.timebase import FRAME_PERIOD

LOOKAHEAD_FRAMES = (0, 1, 2, 4, 6, 8, 10, 14, 20, 30, 38)    # + 0.1 s prosody: 0.1 ... 2 s
CHUNK = 512
SEED = 0
CHUNK_FRAMES = 40


def build_corpus(root: Path, utterances: int, seed: int) -> Path:
    from cospeech_ros_training.synth.corpus import CorpusSettings
    from cospeech_ros_training.synth.corpus import build_corpus as synth

    if not (root / 'truth' / 'meta.json').is_file():
        synth(root, CorpusSettings(utterances, 1, seed), progress=True)
    return root


def stream_poses(bundle, samples: np.ndarray, sample_rate: int, lookahead_frames: int) -> np.ndarray:
    prosody = StreamingProsodyExtractor(sample_rate).stream(samples, CHUNK)
    defaults = StreamSettings()
    streamer = GestureStreamer(bundle, StreamSettings(
        defaults.context_frames, lookahead_frames, defaults.hop_frames,
        min(defaults.blend_frames, lookahead_frames), CHUNK_FRAMES, SEED))
    out = []
    for features in prosody.features:
        out += streamer.push(features)
    out += streamer.flush()
    return np.array([pose for _, pose in out])


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--corpus', help='corpus folder (speech/, motion/); default: a fresh synthetic one')
    p.add_argument('--utterances', type=int, default=15, help='size of the default corpus')
    p.add_argument('--model', help='model bundle; default: the shipped one')
    p.add_argument('--lookahead-frames', type=int, nargs='+', default=list(LOOKAHEAD_FRAMES))
    p.add_argument('--json', help='also write the results here')
    p.add_argument('--plot', help='write the trade-off plot (PNG) here')
    args = p.parse_args(argv)
    threadpool_limits(1)
    bundle = load_model(args.model)
    with tempfile.TemporaryDirectory() as tmp:
        corpus = Path(args.corpus) if args.corpus else build_corpus(Path(tmp) / 'corpus', args.utterances, 1)
        takes = find_corpus_takes(corpus)
        dataset, skipped = prepare_dataset(takes, progress=True)
        wavs = {t.name: t.wav for t in takes}
        offline, real, streamed = [], [], {la: [] for la in args.lookahead_frames}
        for name, features, poses in tqdm(list(zip(dataset.names, dataset.features, dataset.poses)),
                                          desc='streaming', unit='take'):
            audio = read_wav(wavs[name])
            offline.append(generate_poses(bundle, features, SEED, CHUNK_FRAMES, None))
            real.append(poses)
            for la in args.lookahead_frames:
                streamed[la].append(stream_poses(bundle, audio.samples, audio.sample_rate, la))
    for outs in streamed.values():
        for k, (s, o) in enumerate(zip(outs, offline)):
            if s.shape != o.shape:
                raise RuntimeError(f'take {dataset.names[k]}: streaming gave {s.shape}, offline {o.shape}')
    n = len(real)
    real_frames = np.concatenate(real)
    print(f'{n} takes, {len(real_frames)} frames; KDE fits ...', flush=True)
    off_kde = kde_log_likelihood(np.concatenate(offline), real_frames, n)
    hands = JOINT_GROUPS['hands']
    rows = []
    for la in tqdm(args.lookahead_frames, desc='KDE per lookahead', unit='setting'):
        error = np.concatenate([np.linalg.norm(as_joints(s) - as_joints(o), axis=-1)
                                for s, o in zip(streamed[la], offline)])       # (frames, 11) cm
        kde = kde_log_likelihood(np.concatenate(streamed[la]), real_frames, n,
                                 bandwidth=off_kde.bandwidth)
        rows.append({'lookahead_frames': la, 'lookahead_s': round(DEFAULT_LOOKAHEAD + la * FRAME_PERIOD, 3),
                     'error_cm_all_joints': round(float(error.mean()), 3),
                     'error_cm_hands': round(float(error[:, hands].mean()), 3),
                     'error_cm_p95': round(float(np.percentile(error, 95)), 3),
                     'kde_log_likelihood': round(kde.mean, 2),
                     'kde_relative_to_offline': round((kde.mean - off_kde.mean) / abs(off_kde.mean), 4)})
    ok = [r for r in rows if abs(r['kde_relative_to_offline']) <= 0.10]
    result = {'model': str(bundle.path), 'model_kind': bundle.kind,
              'model_description': bundle.description, 'takes': n,
              'frames': len(real_frames), 'corpus': str(args.corpus or 'synthetic, seed 1'),
              'skipped': [s.name for s in skipped], 'seed': SEED, 'chunk_frames': CHUNK_FRAMES,
              'offline_kde_log_likelihood': round(off_kde.mean, 2),
              'offline_kde_standard_error': round(off_kde.standard_error, 2),
              'kde_bandwidth': off_kde.bandwidth,
              'rows': rows,
              'recommended_lookahead_s': min(r['lookahead_s'] for r in ok) if ok else None}
    print('\n'.join(report.quality_section(result, None)))
    if args.plot:
        plot(result, args.plot)
    write_json(args.json, result)
    return result


def plot(result: dict, path: str) -> None:
    plt = pyplot()

    rows = result['rows']
    x = [r['lookahead_s'] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.plot(x, [r['error_cm_all_joints'] for r in rows], 'o-', label='all joints')
    a.plot(x, [r['error_cm_hands'] for r in rows], 's-', label='hands')
    a.set(xlabel='lookahead (s)', ylabel='position error vs offline (cm)',
          title='streaming vs offline output')
    a.legend()
    b.plot(x, [100 * r['kde_relative_to_offline'] for r in rows], 'o-')
    b.axhspan(-10, 10, color='tab:green', alpha=0.15, label='within 10 % of offline')
    b.axhline(0, color='k', lw=0.8)
    b.set(xlabel='lookahead (s)', ylabel='KDE log-likelihood vs offline (%)',
          title='likelihood of the real motion')
    b.legend()
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.suptitle(f'{result["model_description"]}, {result["takes"]} takes ({result["frames"]} frames)')
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == '__main__':
    main()
