"""The NumPy generator the runtime uses against the torch model it was trained as.

Parity is measured in the model's scaled output space ([-1, 1] per pose value), where the
authors' reference vectors are, and held to 1e-5: on their released checkpoint, on the shipped
bundle, on a random CGAN bundle, and through the streaming windows gesture_node runs.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from cospeech_ros_training.model.networks import Generator, generator_of_bundle
from inputs import shared_path

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.model.bundle import ModelBundle, build_meta, load_bundle, save_bundle
from cospeech_ros.model.generate import default_bundle_path
from cospeech_ros.model.inference import NumpyGenerator
from cospeech_ros.model.noise import noise_sequence
from cospeech_ros.model.scaler import MinMaxScaler
from cospeech_ros.streaming.gesture_stream import GestureStreamer, StreamSettings

TOLERANCE = 1e-5
REFERENCES = ['en_gb_f', 'en_us_m', 'ja']


def torch_twin(generator: NumpyGenerator, weights: dict) -> Generator:
    G = Generator(generator.speech_size, generator.noise_size, generator.pose_size,
                  generator.hidden_size)
    G.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in weights.items()})
    return G.eval()


class TorchBacked:
    """networks.Generator behind NumpyGenerator's call signature, to run a bundle through torch."""

    def __init__(self, model: Generator) -> None:
        self.model, self.noise_size = model, model.noise_size

    def __call__(self, speech, noise=None):
        with torch.no_grad():
            z = None if noise is None else torch.from_numpy(np.asarray(noise, dtype=np.float32))
            return self.model(torch.from_numpy(np.asarray(speech, dtype=np.float32)), z).numpy()


@pytest.fixture(scope='module')
def checkpoint() -> dict:
    path = shared_path('reference', 'checkpoint', 'unroll_1000.pt')
    return {k: v.numpy() for k, v in torch.load(path, map_location='cpu', weights_only=True).items()}


@pytest.mark.parametrize('name', REFERENCES)
def test_numpy_generator_reproduces_the_authors_vectors(checkpoint, name):
    ref = np.load(shared_path('reference', 'prosody', f'{name}.ref.npz'))
    G = NumpyGenerator(checkpoint, 6, 10, 33, 128)
    out = G(ref['gen_input'][:, None], ref['gen_noise'][:, None])[:, 0]
    np.testing.assert_allclose(out, ref['gen_output'], rtol=0, atol=TOLERANCE)
    with torch.no_grad():
        twin = torch_twin(G, checkpoint)(torch.from_numpy(ref['gen_input'])[:, None],
                                         torch.from_numpy(ref['gen_noise'])[:, None])[:, 0].numpy()
    np.testing.assert_allclose(out, twin, rtol=0, atol=TOLERANCE)


def test_a_batch_gives_each_sequence_its_own_output(checkpoint):
    rng = np.random.default_rng(0)
    speech, noise = rng.uniform(-1, 1, (30, 3, 6)), rng.standard_normal((30, 3, 10))
    G = NumpyGenerator(checkpoint, 6, 10, 33, 128)
    batch = G(speech, noise)
    for b in range(3):
        np.testing.assert_allclose(batch[:, b], G(speech[:, b:b + 1], noise[:, b:b + 1])[:, 0],
                                   rtol=0, atol=1e-6)


def test_the_noise_must_match_the_speech(checkpoint):
    G = NumpyGenerator(checkpoint, 6, 10, 33, 128)
    with pytest.raises(ValueError, match='noise must be'):
        G(np.zeros((5, 1, 6)), np.zeros((4, 1, 10)))
    with pytest.raises(ValueError, match='noise must be'):
        G(np.zeros((5, 1, 6)))


@pytest.fixture(scope='module')
def random_cgan(tmp_path_factory):
    torch.manual_seed(3)
    G = Generator()
    path = tmp_path_factory.mktemp('cgan') / 'cgan.safetensors'
    save_bundle(path, G, MinMaxScaler(np.array([0, -.1, -.01, 0, -.1, -.01]),
                                      np.array([2, .1, .01, 2, .1, .01])),
                MinMaxScaler(np.full(33, -60.0), np.full(33, 160.0)), build_meta('cgan', G, {}, {}))
    return path


def scaled(bundle: ModelBundle, poses_cm: np.ndarray) -> np.ndarray:
    return bundle.pose_scaler.transform(poses_cm)


@pytest.mark.parametrize('which', ['shipped', 'random_cgan'])
def test_bundles_generate_as_their_torch_model_offline_and_streaming(which, random_cgan):
    path = default_bundle_path() if which == 'shipped' else random_cgan
    bundle = load_bundle(path)
    twin = ModelBundle(TorchBacked(generator_of_bundle(path)),
                       bundle.speech_scaler, bundle.pose_scaler, bundle.meta, bundle.path)
    wav = shared_path('reference', 'prosody', 'ja.wav')
    features = extract_prosody(read_wav(wav)).features
    noise = noise_sequence(len(features), bundle.noise_size, 40, 0) if bundle.noise_size else None
    np.testing.assert_allclose(scaled(bundle, bundle.generate(features, noise)),
                               scaled(bundle, twin.generate(features, noise)), rtol=0, atol=TOLERANCE)
    settings = StreamSettings(context_frames=40, lookahead_frames=6, hop_frames=2, blend_frames=4)
    streams = []
    for b in (bundle, twin):
        streamer = GestureStreamer(b, settings)
        frames = [pose for f in features for _, pose in streamer.push(f)]
        frames += [pose for _, pose in streamer.flush()]
        streams.append(scaled(b, np.array(frames)))
    assert len(streams[0]) == len(features)
    np.testing.assert_allclose(streams[0], streams[1], rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize('noise_size', [10, 0])
def test_bundle_shape_check_is_the_torch_models_state_dict(noise_size):
    """load_bundle checks weights against parameter_shapes, written out for loading without
    torch: it must stay the networks.Generator state_dict (CGAN and the deterministic baseline)."""
    torch_shapes = {k: tuple(v.shape) for k, v in Generator(6, noise_size, 33, 128).state_dict().items()}
    assert NumpyGenerator.parameter_shapes(6, noise_size, 33, 128) == torch_shapes
