"""Model bundle: one safetensors file with the generator, both scalers and a JSON header.

The JSON (in the safetensors metadata) holds the model sizes, feature definition, skeleton,
generation defaults, training settings and provenance. Loading checks all of it and fails with
a `BundleError` that says what is wrong; it never executes code from the file (safetensors
holds only tensors and strings). Loading and generating need NumPy only (model/inference.py):
PyTorch is for training, where `save_bundle` takes a `networks.Generator`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import safetensors
import safetensors.numpy

from cospeech_ros.features.prosody import FEATURE_COUNT, FEATURE_NAMES
from cospeech_ros.model.inference import NumpyGenerator
from cospeech_ros.model.scaler import MinMaxScaler
from cospeech_ros.motion.skeleton import BONES, HIPS_POSITION_CM, JOINT_NAMES, POSE_SIZE, rigid_bones
from cospeech_ros.timebase import FRAME_RATE

FORMAT = 'cospeech_ros.bundle'
VERSION = 1
KINDS = ('cgan', 'deterministic')
_SCALER_KEYS = ('scaler.speech.min', 'scaler.speech.max', 'scaler.pose.min', 'scaler.pose.max')


class BundleError(ValueError):
    """A model bundle that cannot be used; the message says why and what to do."""


@dataclass
class ModelBundle:
    generator: NumpyGenerator
    speech_scaler: MinMaxScaler
    pose_scaler: MinMaxScaler
    meta: dict
    path: str = ''

    @property
    def kind(self) -> str:
        return self.meta['model']['kind']

    @property
    def description(self) -> str:
        """The method, for people (the kind says only cgan for both GANs), and its F."""
        if self.kind == 'deterministic':
            return 'deterministic baseline (L1)'
        training = self.meta.get('training', {})
        name = {'unrolled': 'unrolled CGAN (Algorithm 2)', 'cgan': 'plain CGAN'}.get(
            training.get('variant'), 'CGAN')
        if training.get('by'):
            name += f' by {training["by"]}'
        chunk, pause = self.chunk_frames, self.pause_frames
        name += f', F = {chunk}' if chunk else ', one noise vector' if chunk == 0 else ''
        return name + (f' per phrase (pauses >= {pause} frames)' if pause else '')

    @property
    def bone_lengths(self) -> np.ndarray | None:
        """The training motion's median length of each bone (cm, BONES order); None if not stored."""
        lengths = self.meta['skeleton'].get('bone_lengths')
        return None if lengths is None else np.asarray(lengths, dtype=float)

    def rigid(self, poses: np.ndarray) -> np.ndarray:
        """Poses as people are shown them: each bone at the training motion's length, directions kept.

        For SkeletonFrame, the markers and previews; the robot is retargeted from the generated
        poses themselves. Unchanged for a bundle without bone lengths.
        """
        lengths = self.bone_lengths
        return np.asarray(poses) if lengths is None else rigid_bones(poses, lengths)

    @property
    def noise_size(self) -> int:
        return self.generator.noise_size

    @property
    def chunk_frames(self) -> int | None:
        """Algorithm 1's F chosen on dev by cospeech-select (0 = one noise vector); None = none."""
        return self.meta.get('generation', {}).get('chunk_frames')

    @property
    def pause_frames(self) -> int | None:
        """The pause (frames) that starts a noise chunk at the next phrase, chosen on dev; None = off."""
        return self.meta.get('generation', {}).get('pause_frames')

    def generate(self, features: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """Unscaled features (T, 6) and per-frame noise (T, noise_size) -> poses (T, 33) cm."""
        features = np.asarray(features)
        if features.ndim != 2 or features.shape[1] != FEATURE_COUNT:
            raise ValueError(f'features must be (T, {FEATURE_COUNT}), got {features.shape}')
        if not len(features):
            return np.zeros((0, POSE_SIZE))
        speech = self.speech_scaler.transform(features).astype(np.float32)
        z = None
        if self.noise_size:
            if noise is None or np.shape(noise) != (len(features), self.noise_size):
                raise ValueError(f'noise must be ({len(features)}, {self.noise_size}), got '
                                 f'{None if noise is None else np.shape(noise)}')
            z = np.asarray(noise, dtype=np.float32)[:, None]
        out = self.generator(speech[:, None], z)[:, 0]
        return self.pose_scaler.inverse_transform(out)


def build_meta(kind: str, generator, training: dict, provenance: dict,
               bone_lengths: np.ndarray | None = None) -> dict:
    """A bundle's header; `bone_lengths`: the training motion's median length per bone (cm)."""
    skeleton = {'joints': list(JOINT_NAMES), 'bones': [list(b) for b in BONES],
                'units': 'cm', 'hips': HIPS_POSITION_CM.tolist(),
                'frame': 'y up, facing -z, left -x'}
    if bone_lengths is not None:
        skeleton['bone_lengths'] = [round(float(v), 4) for v in bone_lengths]
    return {
        'format': FORMAT,
        'version': VERSION,
        'model': {'kind': kind, 'speech_size': generator.speech_size,
                  'noise_size': generator.noise_size, 'pose_size': generator.pose_size,
                  'hidden_size': generator.hidden_size},
        'features': {'definition': 'wu2021-prosody', 'names': list(FEATURE_NAMES),
                     'frame_rate': FRAME_RATE},
        'skeleton': skeleton,
        'training': training,
        'provenance': provenance,
    }


def save_bundle(path: str | Path, generator, speech_scaler: MinMaxScaler,
                pose_scaler: MinMaxScaler, meta: dict) -> None:
    """Write a bundle; its weights are stored as float32.

    `generator` is a trained networks.Generator (torch), or anything with its sizes and a
    state_dict of NumPy arrays.
    """
    tensors = {f'generator.{k}': np.ascontiguousarray(
        v.detach().cpu().float().numpy() if hasattr(v, 'detach') else v, dtype=np.float32)
        for k, v in generator.state_dict().items()}
    for key, values in zip(_SCALER_KEYS, (speech_scaler.data_min, speech_scaler.data_max,
                                          pose_scaler.data_min, pose_scaler.data_max)):
        tensors[key] = np.asarray(values, dtype=np.float64)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    safetensors.numpy.save_file(tensors, str(path), metadata={'cospeech_bundle': json.dumps(meta)})


def read_meta(path: str | Path) -> dict:
    """A bundle's JSON header alone, without its weights (unchecked: load_bundle checks)."""
    try:
        with safetensors.safe_open(str(path), framework='np') as f:
            return json.loads((f.metadata() or {})['cospeech_bundle'])
    except Exception as err:  # safetensors raises several error types for corrupt files
        raise BundleError(f'{path} has no readable cospeech_ros bundle header ({err})') from err


def copy_with_meta(source: str | Path, target: str | Path, **sections) -> Path:
    """A copy of a bundle file whose JSON header has `sections` added (e.g. generation=...)."""
    meta = read_meta(source)
    tensors = safetensors.numpy.load_file(str(source))
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    safetensors.numpy.save_file(tensors, str(target),
                                metadata={'cospeech_bundle': json.dumps(meta | sections)})
    return target


def load_bundle(path: str | Path) -> ModelBundle:
    path = Path(path)
    if not path.is_file():
        raise BundleError(f'model bundle {path} not found: give an existing .safetensors bundle '
                          f'(cospeech-train writes one) or leave the parameter empty for the '
                          f'shipped default')
    try:
        with safetensors.safe_open(str(path), framework='np') as f:
            header = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except Exception as err:  # safetensors raises several error types for corrupt files
        raise BundleError(f'{path} is not a readable safetensors model bundle ({err}); '
                          f'regenerate it with cospeech-train or restore the file') from err
    if 'cospeech_bundle' not in header:
        raise BundleError(f'{path} is a safetensors file but not a cospeech_ros bundle '
                          f'(no cospeech_bundle metadata)')
    try:
        meta = json.loads(header['cospeech_bundle'])
    except json.JSONDecodeError as err:
        raise BundleError(f'{path}: corrupt bundle metadata ({err})') from err
    _check_meta(path, meta)
    m = meta['model']
    sizes = (m['speech_size'], m['noise_size'], m['pose_size'], m['hidden_size'])
    expected = NumpyGenerator.parameter_shapes(*sizes)
    weights = {k[len('generator.'):]: v for k, v in tensors.items() if k.startswith('generator.')}
    missing = sorted(set(expected) - set(weights))
    extra = sorted(set(weights) - set(expected))
    wrong = sorted(k for k in set(expected) & set(weights) if weights[k].shape != expected[k])
    if missing or extra or wrong:
        raise BundleError(f'{path}: generator weights do not fit the declared model '
                          f'(missing {missing}, unexpected {extra}, wrong shape {wrong})')
    if not all(np.all(np.isfinite(v)) for v in weights.values()):
        raise BundleError(f'{path}: generator weights contain NaN or Inf')
    generator = NumpyGenerator(weights, *sizes)
    scalers = []
    for key, size in zip(_SCALER_KEYS, (m['speech_size'],) * 2 + (m['pose_size'],) * 2):
        if key not in tensors or tuple(tensors[key].shape) != (size,):
            raise BundleError(f'{path}: scaler {key} missing or not of size {size}')
        values = tensors[key].astype(np.float64)
        if not np.all(np.isfinite(values)):
            raise BundleError(f'{path}: scaler {key} contains NaN or Inf')
        scalers.append(values)
    return ModelBundle(generator, MinMaxScaler(scalers[0], scalers[1]),
                       MinMaxScaler(scalers[2], scalers[3]), meta, str(path))


def _check_meta(path: Path, meta: dict) -> None:
    if meta.get('format') != FORMAT:
        raise BundleError(f'{path}: not a {FORMAT} file (format {meta.get("format")!r})')
    if meta.get('version') != VERSION:
        raise BundleError(f'{path}: bundle version {meta.get("version")} but this cospeech_ros '
                          f'reads version {VERSION}; re-export it with this version')
    m = meta.get('model', {})
    if m.get('kind') not in KINDS:
        raise BundleError(f'{path}: unknown model kind {m.get("kind")!r} (expected {KINDS})')
    if m.get('speech_size') != FEATURE_COUNT or m.get('pose_size') != POSE_SIZE:
        raise BundleError(f'{path}: model takes {m.get("speech_size")} features and makes '
                          f'{m.get("pose_size")} pose values; this package needs '
                          f'{FEATURE_COUNT} and {POSE_SIZE}')
    if meta.get('features', {}).get('names') != list(FEATURE_NAMES):
        raise BundleError(f'{path}: feature definition {meta.get("features")} differs from '
                          f'{list(FEATURE_NAMES)}')
    if meta.get('skeleton', {}).get('joints') != list(JOINT_NAMES):
        raise BundleError(f'{path}: skeleton {meta.get("skeleton", {}).get("joints")} differs '
                          f'from the 11-joint layout {list(JOINT_NAMES)}')
    if not isinstance(m.get('noise_size'), int) or not isinstance(m.get('hidden_size'), int):
        raise BundleError(f'{path}: model sizes missing from the bundle metadata')
    lengths = meta['skeleton'].get('bone_lengths')
    if lengths is not None and not (isinstance(lengths, list) and len(lengths) == len(BONES) and all(
            isinstance(v, (int, float)) and np.isfinite(v) and v > 0 for v in lengths)):
        raise BundleError(f'{path}: skeleton.bone_lengths must be {len(BONES)} positive lengths in cm, '
                          f'got {lengths!r}; re-export the bundle with cospeech-train')
