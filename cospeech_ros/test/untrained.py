"""An untrained CGAN generator without PyTorch, for the runtime's tests.

The state_dict keys and shapes of networks.Generator (NumpyGenerator.parameter_shapes) drawn as
torch initialises them: nn.Linear's weights and biases uniform within 1/sqrt(fan_in), nn.LSTM's
within 1/sqrt(hidden_size). save_bundle writes it like a trained one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cospeech_ros.model.inference import NumpyGenerator


@dataclass(frozen=True)
class UntrainedGenerator:
    seed: int = 0
    noise_gain: float = 1.0     # scales the noise input layer (noise_size 0: the baseline's shape)
    speech_size: int = 6
    noise_size: int = 10
    pose_size: int = 33
    hidden_size: int = 128

    def state_dict(self) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        shapes = NumpyGenerator.parameter_shapes(self.speech_size, self.noise_size, self.pose_size,
                                                 self.hidden_size)
        weights = {}
        for key, shape in shapes.items():
            if key.startswith('rnn.'):
                bound = 1 / np.sqrt(self.hidden_size)
            else:
                bound = 1 / np.sqrt(shapes[key.rsplit('.', 1)[0] + '.weight'][1])
            weights[key] = rng.uniform(-bound, bound, shape).astype(np.float32)
        if self.noise_size:
            weights['n_fc.weight'] *= np.float32(self.noise_gain)
        return weights
