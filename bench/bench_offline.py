"""Real-time factor of the offline pipeline, one thread: features + generation + retargeting.

What `cospeech-generate` and the GenerateGesture service do for a whole utterance: Praat
prosody (`extract_prosody`), the generator with Algorithm 1 noise, and retargeting to the
robot's joints with its limits. Speech: espeak-ng sentences with pauses (bench/live.py), cut to
each length. RTF = CPU-side wall seconds / audio seconds (best of `--repeats`; < 1 is faster
than real time). `generation` is the NumPy forward pass the runtime uses (model/inference.py);
`generation_torch` the same weights through the torch model training uses, for comparison.

    scripts/env.sh python bench/bench_offline.py
    scripts/env.sh python bench/bench_offline.py --seconds 10 60 --robot nao --json out.json
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import report
import torch
from cospeech_ros_training.model.networks import generator_of_bundle
from live import RATE_HZ, speech, write_json
from threadpoolctl import threadpool_info, threadpool_limits

from cospeech_ros.features.audio import Audio
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.model.generate import generate_poses, load_model
from cospeech_ros.model.noise import noise_sequence
from cospeech_ros.retarget.robot import Retargeter, RobotConfig


def torch_generation(bundle):
    """The bundle's weights in networks.Generator: (features) -> scaled output, as torch runs it."""
    g, G = bundle.generator, generator_of_bundle(bundle.path)

    def run(features):
        speech = torch.from_numpy(bundle.speech_scaler.transform(features).astype(np.float32))[:, None]
        noise = None
        if g.noise_size:
            noise = torch.from_numpy(noise_sequence(len(features), g.noise_size, 40, 0))[:, None]
        with torch.no_grad():
            return G(speech, noise)
    return run


def best_of(repeats: int, step):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = step()
        times.append(time.perf_counter() - start)
    return min(times), result


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--seconds', type=float, nargs='+', default=[2.4, 10.0, 60.0],
                   help='utterance lengths (2.4 s: about one streaming window of gesture_node)')
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--robot', default='sim')
    p.add_argument('--model', help='model bundle; default: the shipped one')
    p.add_argument('--json', help='also write the results here')
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    bundle = load_model(args.model)
    torch_generate = torch_generation(bundle)
    robot = RobotConfig.load(args.robot)
    samples = speech(max(args.seconds) / 60)
    warmup = extract_prosody(Audio(samples[:RATE_HZ], RATE_HZ)).features
    generate_poses(bundle, warmup, 0)
    torch_generate(warmup)          # loads torch's kernels (and their thread pools) before the limit
    threadpool_limits(1)
    rows = []
    for seconds in args.seconds:
        audio = Audio(samples[:round(seconds * RATE_HZ)], RATE_HZ)
        t_features, prosody = best_of(args.repeats, lambda a=audio: extract_prosody(a))
        t_generate, poses = best_of(args.repeats, lambda f=prosody.features: generate_poses(bundle, f, 0))
        t_torch, _ = best_of(args.repeats, lambda f=prosody.features: torch_generate(f))
        t_retarget, _ = best_of(args.repeats, lambda x=poses: Retargeter(robot).retarget(x))
        total = t_features + t_generate + t_retarget
        rows.append({'audio_s': round(audio.duration, 2), 'frames': len(poses), 'robot': robot.name,
                     'model_kind': bundle.kind, 'model_description': bundle.description,
                     'threads': max(torch.get_num_threads(),
                                                             *(i['num_threads'] for i in threadpool_info())),
                     'seconds': {'features': round(t_features, 4), 'generation': round(t_generate, 4),
                                 'retargeting': round(t_retarget, 4), 'total': round(total, 4),
                                 'generation_torch': round(t_torch, 4)},
                     'rtf': {'features': round(t_features / audio.duration, 5),
                             'generation': round(t_generate / audio.duration, 5),
                             'retargeting': round(t_retarget / audio.duration, 5),
                             'total': round(total / audio.duration, 5)}})
    print('\n'.join(report.offline_section(rows)))
    write_json(args.json, rows)
    return rows


if __name__ == '__main__':
    main()
