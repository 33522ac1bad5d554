"""Build the synthetic corpus in the authors' layout, with its ground truth.

speech/audio<ID>.wav and motion/gesture<ID>.bvh as the authors' corpus, and in truth/:

    truth/meta.json          the generator's parameters, seeds and per-utterance annotations
    truth/<ID>.npz           samples (K, T, 33): K draws of the motion for that speech, as poses
                             (sample 0 is the one in motion/gesture<ID>.bvh)
"""

from __future__ import annotations

import json
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from cospeech_ros.features.audio import Audio, read_wav, write_wav
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros_training.motion.bvh import Bvh
from cospeech_ros_training.motion.joint_maps import builtin_maps, bvh_to_poses
from cospeech_ros_training.synth import gestures
from cospeech_ros_training.synth.settings import CorpusSettings
from cospeech_ros_training.synth.skeleton import FPS, FRAME_TIME, arm_ik, synthetic_joints, write_motion
from cospeech_ros_training.synth.speech import draw_utterance, render

FIRST_ID = 20
TRAILING_SILENCE_S = 0.7


def _rng(seed: int, *keys: int) -> np.random.Generator:
    return np.random.default_rng([seed, *keys])


def torso_rotations(script: gestures.GestureScript, frames: int, rng) -> dict[str, Rotation]:
    """Slow sway of the chest and a head nod on every stroke (degrees -> Rotation per frame)."""
    t = np.arange(frames) / FPS
    sway = np.column_stack([1.5 * np.sin(2 * np.pi * 0.15 * t + rng.uniform(0, 6.3)),
                            1.0 * np.sin(2 * np.pi * 0.11 * t + rng.uniform(0, 6.3)),
                            2.0 * np.sin(2 * np.pi * 0.07 * t + rng.uniform(0, 6.3))])
    nod = np.zeros(frames)
    for stroke in script.strokes:
        nod += 0.4 * stroke.size_cm * np.exp(-0.5 * ((t - stroke.time) / 0.08) ** 2)
    head = np.column_stack([np.zeros(frames), nod, np.zeros(frames)])
    return {'Spine1': Rotation.from_euler('ZXY', sway, degrees=True),
            'Head': Rotation.from_euler('ZXY', head, degrees=True)}


def motion_for(script: gestures.GestureScript, frames: int, rng) -> dict[str, np.ndarray]:
    """Local ZXY rotations (degrees) for every driven joint."""
    joints = {j.name: j for j in synthetic_joints()}
    torso = torso_rotations(script, frames, rng)
    local = {name: r.as_euler('ZXY', degrees=True) for name, r in torso.items()}
    spine1 = torso['Spine1']
    p_spine1 = np.array([0.0, 60.0, 0.0]) + joints['Spine'].offset + joints['Spine1'].offset
    for side, hand in (('Left', 'left'), ('Right', 'right')):
        shoulder = p_spine1 + spine1.apply(joints[f'{side}Shoulder'].offset + joints[f'{side}Arm'].offset)
        upper = float(np.linalg.norm(joints[f'{side}ForeArm'].offset))
        fore = float(np.linalg.norm(joints[f'{side}Hand'].offset))
        arm, forearm = arm_ik(shoulder, script.hands[hand], upper, fore, side, spine1)
        local[f'{side}Arm'], local[f'{side}ForeArm'] = arm, forearm
    return local


def _poses(local: dict[str, np.ndarray], frames: int) -> np.ndarray:
    """The poses cospeech-prepare would read from the BVH of these rotations (20 fps, cm)."""
    joints = synthetic_joints()
    motion = np.zeros((frames, sum(len(j.channels) for j in joints)))
    for j in joints:
        if j.name in local:
            motion[:, j.channel_start + 3:j.channel_start + 6] = local[j.name]
    header = float(f"{FRAME_TIME:.7f}")      # what write_bvh puts in the file
    bvh = Bvh(joints, motion, header, header, frames)
    return bvh_to_poses(bvh, builtin_maps()['takeuchi'])


def build_utterance(root: Path, index: int, settings: CorpusSettings) -> dict:
    take = FIRST_ID + index
    spec = draw_utterance(_rng(settings.seed, index, 0))
    wav = render(spec, root / 'speech' / f'audio{take}.wav')
    audio = read_wav(wav)
    # The take goes on a little after the speech, as a recording does: room for the retraction.
    audio = Audio(np.concatenate([audio.samples, np.zeros(round(TRAILING_SILENCE_S * audio.sample_rate))]),
                  audio.sample_rate)
    write_wav(wav, audio)
    prosody = extract_prosody(audio)
    frames = round(audio.duration * FPS)
    samples, scripts = [], []
    for k in range(settings.samples):
        rng = _rng(settings.seed, index, 1 + k)
        script = gestures.draw_script(prosody, audio.duration, FPS, rng)
        local = motion_for(script, frames, rng)
        if k == 0:
            write_motion(root / 'motion' / f'gesture{take}.bvh', synthetic_joints(), local, frames)
        samples.append(_poses(local, frames).astype(np.float32))
        scripts.append(script.to_json())
    np.savez_compressed(root / 'truth' / f'{take}.npz', samples=np.stack(samples))
    return {'take': str(take), 'utterance': asdict(spec), 'duration': audio.duration,
            'samples': scripts}


def build_corpus(root: str | Path, settings: CorpusSettings = CorpusSettings(),
                 workers: int | None = None, progress: bool = True) -> Path:
    root = Path(root)
    for sub in ('speech', 'motion', 'truth'):
        (root / sub).mkdir(parents=True, exist_ok=True)
    workers = workers or min(2, os.cpu_count() or 1)
    # forkserver, not fork: a caller with threads (rclpy's middleware in a test process, a
    # progress bar's monitor) would hand its workers locks held by threads that do not exist there
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('forkserver')) as pool:
        futures = [pool.submit(build_utterance, root, i, settings) for i in range(settings.utterances)]
        entries = [f.result() for f in tqdm(futures, desc='synth corpus', unit='utt',
                                             disable=not progress)]
    meta = {
        'generator': 'cospeech_ros_training.synth', 'settings': asdict(settings),
        'modes': list(gestures.MODES), 'mode_probabilities': list(gestures.MODE_PROBABILITIES),
        'height_cm_per_semitone': gestures.HEIGHT_CM_PER_SEMITONE,
        'size_cm_per_db': gestures.SIZE_CM_PER_DB, 'stroke_probability': gestures.STROKE_PROBABILITY,
        'rest': {k: v.tolist() for k, v in gestures.REST.items()},
        'hold': {k: v.tolist() for k, v in gestures.HOLD.items()},
        'minutes': sum(e['duration'] for e in entries) / 60, 'utterances': entries,
    }
    (root / 'truth' / 'meta.json').write_text(json.dumps(meta, indent=1))
    return root
