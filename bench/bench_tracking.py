"""How far an arm lags behind what gesture_node commands: the session on espeak-ng speech.

Each sentence's prosody (`extract_prosody`) goes through `GestureSession` with gesture_node's
defaults (the model's own noise chunk length, latency 0) frame by frame on a simulated clock,
each hop handed to the controller `delivery` ms after its frame; the controller plays them by
joint_trajectory_controller's rules (the session's own `playback`) and an arm follows it at
100 Hz under the robot's velocity and acceleration limits (`RateLimiter`, as sim_arm_node
does), through the tail's flush and the glide to rest. Reported per model: the worst
|commanded - actual| over all sentences and delays (rad), the mean of each run's worst, and
the run that gave the worst. test_launch_pipeline.py bounds the same quantity by 0.5 rad, live
and on a loaded machine; this is the part of it that the motion itself causes, without timing
noise.

    scripts/env.sh python bench/bench_tracking.py
    scripts/env.sh python bench/bench_tracking.py --model out/model/runs/cgan/selected.safetensors
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from live import SENTENCES, write_json
from tqdm import tqdm

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.prosody import ProsodyFrames, extract_prosody
from cospeech_ros.model.generate import chunk_frames_for, load_model
from cospeech_ros.retarget.limits import RateLimiter
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.streaming.gesture_stream import StreamSettings
from cospeech_ros.streaming.session import TICK_FRAMES, GestureSession, SessionSettings
from cospeech_ros.timebase import FRAME_NS

ARM_NS = 10_000_000            # the arm's control period: 100 Hz, sim_arm_node's default
IDLE_S = 3.0                   # after the speech: the tail, then the glide to rest
UTTERANCES = [*SENTENCES, ('en-us', 'Hi!')]


def worst_lag(bundle, robot: RobotConfig, prosody: ProsodyFrames, delivery_ns: int) -> float:
    stream = StreamSettings(chunk_frames=chunk_frames_for(bundle, -1))
    session = GestureSession(bundle, robot, SessionSettings(stream=stream))
    arm = RateLimiter(robot.limits, ARM_NS / 1e9, robot.rest)
    worst, t = 0.0, 0
    features, voiced = prosody.features, prosody.voiced
    for i in range(len(features) + round(IDLE_S / (FRAME_NS / 1e9))):
        frame_ns = (i + 1) * FRAME_NS
        while t < frame_ns:
            t += ARM_NS
            target = session.playback.sample(t / 1e9)
            worst = max(worst, float(np.abs(target - arm.step(target)).max()))
        sent_ns = frame_ns + delivery_ns
        hops = session.prosody(features[i], i, frame_ns, bool(voiced[i]), sent_ns) \
            if i < len(features) else []
        if i % TICK_FRAMES == 0:
            hops += session.tick(sent_ns)
        for hop in hops:
            session.sent(hop, sent_ns)
    return worst


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--model', nargs='+', default=['default', 'baseline'],
                        help='shipped model names or bundle paths')
    parser.add_argument('--robot', default='sim', help='robot config (sim, nao, pepper or a YAML file)')
    parser.add_argument('--delivery-ms', type=float, nargs='+', default=[5.0, 25.0],
                        help='how long after its frame each hop reaches the controller')
    parser.add_argument('--json', help='write the figures here')
    args = parser.parse_args(argv)
    robot = RobotConfig.load(args.robot)
    with tempfile.TemporaryDirectory() as tmp:
        takes = []
        for k, (voice, text) in enumerate(UTTERANCES):
            wav = Path(tmp) / f'{k}.wav'
            subprocess.run(['espeak-ng', '-v', voice, '-w', str(wav), text], check=True)
            takes.append((text, extract_prosody(read_wav(wav))))
    results = {}
    runs = [(m, text, prosody, d) for m in args.model for text, prosody in takes for d in args.delivery_ms]
    lags: dict[str, list] = {m: [] for m in args.model}
    bundles = {m: load_model(m) for m in args.model}
    for model, text, prosody, delivery in tqdm(runs, desc='sessions', unit='run'):
        lags[model].append((worst_lag(bundles[model], robot, prosody, round(delivery * 1e6)), text, delivery))
    print('| model | worst lag (rad) | mean of each run\'s worst (rad) | worst run |')
    print('|---|---|---|---|')
    for model, values in lags.items():
        worst = max(values)
        mean = float(np.mean([v for v, _, _ in values]))
        results[model] = {'worst_rad': round(worst[0], 3), 'mean_worst_rad': round(mean, 3),
                          'worst_sentence': worst[1], 'worst_delivery_ms': worst[2], 'runs': len(values)}
        print(f'| {model} | {worst[0]:.3f} | {mean:.3f} | "{worst[1]}", {worst[2]:g} ms |')
    write_json(args.json, {'robot': robot.name, 'delivery_ms': args.delivery_ms, 'models': results})
    return results


if __name__ == '__main__':
    main()
