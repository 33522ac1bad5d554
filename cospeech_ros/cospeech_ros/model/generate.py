"""Generation: speech -> features -> noise schedule (Algorithm 1) -> generator -> poses (cm)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from cospeech_ros.features.audio import Audio
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.features.silence_gate import silence_gated
from cospeech_ros.model.bundle import BundleError, ModelBundle, load_bundle
from cospeech_ros.model.noise import noise_sequence

DEFAULT_BUNDLE_NAME = 'default.safetensors'
DEFAULT_CHUNK_FRAMES = 40          # Algorithm 1's F for a model that did not choose one on dev
MODEL_CHUNK_FRAMES = -1            # a request for the model's own F


def chunk_frames_for(bundle: ModelBundle, requested: int = MODEL_CHUNK_FRAMES) -> int | None:
    """Algorithm 1's F to generate with (None = one noise vector).

    `requested` frames, 0 for one vector, or -1 for the F chosen for the model on dev
    (cospeech-select), else 40.
    """
    if requested == MODEL_CHUNK_FRAMES:
        requested = DEFAULT_CHUNK_FRAMES if bundle.chunk_frames is None else bundle.chunk_frames
    if requested < 0:
        raise ValueError(f'chunk_frames must be -1 (the model\'s), 0 (one noise vector) or a '
                         f'number of frames, got {requested}')
    return requested or None


def pause_frames_for(bundle: ModelBundle, requested: int = MODEL_CHUNK_FRAMES) -> int | None:
    """The pause that starts a phrase's noise chunk (None = Algorithm 1's fixed chunks).

    `requested` frames, 0 for fixed chunks, or -1 for the model's own choice on dev.
    """
    if requested == MODEL_CHUNK_FRAMES:
        return bundle.pause_frames or None
    if requested < 0:
        raise ValueError(f'pause_frames must be -1 (the model\'s), 0 (fixed chunks) or a number '
                         f'of frames, got {requested}')
    return requested or None


# the bundles shipped in the package, by the name a user may give instead of a path
SHIPPED = {'default': DEFAULT_BUNDLE_NAME, 'baseline': 'baseline.safetensors'}


def default_bundle_path(name: str = 'default') -> Path:
    return Path(str(resources.files('cospeech_ros') / 'models' / SHIPPED[name]))


def load_model(path: str | Path | None = None) -> ModelBundle:
    """The bundle at `path`, a shipped one by name (default, baseline), or the default."""
    if path and str(path) not in SHIPPED:
        return load_bundle(path)
    shipped = default_bundle_path(str(path or 'default'))
    if not shipped.is_file():
        raise BundleError(f'the {path or "default"} model is not shipped in this build ({shipped} is '
                          f'missing); train one with cospeech-train and pass it with --model')
    return load_bundle(shipped)


def generate_poses(bundle: ModelBundle, features: np.ndarray, seed: int | None = None,
                   chunk_frames: int | None = MODEL_CHUNK_FRAMES,
                   pause_frames: int | None = MODEL_CHUNK_FRAMES,
                   silence_gate_db: float | None = None) -> np.ndarray:
    """(T, 6) unscaled features -> (T, 33) poses in cm.

    `chunk_frames`: Algorithm 1's F; MODEL_CHUNK_FRAMES (the default) = the model's own, as the
    nodes and cospeech-generate use it (40 for a bundle that has none); None or 0 = one noise
    vector.
    `pause_frames`: chunks also start at phrase onsets after pauses this long (model/noise.py);
    MODEL_CHUNK_FRAMES = the model's own choice, None or 0 = Algorithm 1's fixed chunks.
    0 means off as in a bundle's header and on the command line, so a header's value passes as is.
    `silence_gate_db`: frames this far under the voiced median intensity read as silence
    (features/silence_gate.py); None = the features as they are.
    """
    features = silence_gated(features, silence_gate_db)
    if chunk_frames is not None:
        chunk_frames = chunk_frames_for(bundle, chunk_frames)
    if pause_frames is not None:
        pause_frames = pause_frames_for(bundle, pause_frames)
    noise = None
    if bundle.noise_size:
        features = np.asarray(features)
        noise = noise_sequence(len(features), bundle.noise_size, chunk_frames, seed, pause_frames,
                               features if pause_frames else None)
    return bundle.generate(features, noise)


def generate_from_audio(bundle: ModelBundle, audio: Audio, seed: int | None = None,
                        chunk_frames: int | None = MODEL_CHUNK_FRAMES, samples: int = 1,
                        pause_frames: int | None = MODEL_CHUNK_FRAMES,
                        silence_gate_db: float | None = None) -> np.ndarray:
    """(samples, T, 33) poses for one utterance; sample k uses seed + k (when seed is given)."""
    features = extract_prosody(audio).features
    seeds = [None if seed is None else seed + k for k in range(samples)]
    return np.stack([generate_poses(bundle, features, s, chunk_frames, pause_frames, silence_gate_db)
                     for s in seeds])
