"""The generator's forward pass in NumPy: what the nodes and `cospeech-generate` run.

Written by hand because the model is small and fixed (two linear layers in, a 2-layer
bidirectional LSTM, one linear layer out; 0.67 M parameters) and a robot's small computer
should not carry PyTorch's import time and resident memory for it (docs/performance.md has
both, before and after). ONNX Runtime was the alternative: another large dependency and an
export step to keep in sync with training, for a model this small and fixed. The forward pass
runs both directions of a layer in one step, so a window costs T small matmuls per layer;
bench/bench_offline.py times it beside the torch model.

Parameter names, shapes and gate order (input, forget, cell, output) are torch.nn.LSTM's, so
the weights of a `networks.Generator` state_dict (and the authors' checkpoint) load unchanged;
`test_inference.py` holds it to the torch model within 1e-5.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

LEAK = 1e-2          # leaky ReLU slope of the authors' models.py (networks.py imports it from here)


def _leaky_relu(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0, x, LEAK * x)


class NumpyGenerator:
    """G of networks.Generator from its state_dict as NumPy arrays; float32, batch (T, B, D)."""

    def __init__(self, weights: Mapping[str, np.ndarray], speech_size: int, noise_size: int,
                 pose_size: int, hidden_size: int) -> None:
        self.speech_size, self.noise_size = speech_size, noise_size
        self.pose_size, self.hidden_size = pose_size, hidden_size
        w = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in weights.items()}
        self.i_fc = (w['i_fc.weight'].T.copy(), w['i_fc.bias'])
        self.n_fc = (w['n_fc.weight'].T.copy(), w['n_fc.bias']) if noise_size else None
        self.o_fc = (w['o_fc.weight'].T.copy(), w['o_fc.bias'])
        # sigmoid(x) = (1 + tanh(x / 2)) / 2: with the input, forget and output gates' rows
        # halved here, one tanh over all four gates serves the three sigmoids and the cell gate
        # (tanh is several times cheaper than a separate sigmoid ufunc on this machine).
        half = np.ones(4 * hidden_size, dtype=np.float32)
        half[:2 * hidden_size] = half[3 * hidden_size:] = 0.5
        # per layer: input weights of both directions side by side (D, 8H) and their summed
        # biases, and the recurrent weights stacked by direction (2, H, 4H)
        self.layers = []
        for layer in range(2):
            dirs = [f'l{layer}', f'l{layer}_reverse']
            w_ih = np.concatenate([w[f'rnn.weight_ih_{d}'].T * half for d in dirs], axis=1)
            b = np.concatenate([(w[f'rnn.bias_ih_{d}'] + w[f'rnn.bias_hh_{d}']) * half for d in dirs])
            w_hh = np.stack([w[f'rnn.weight_hh_{d}'].T * half for d in dirs])
            self.layers.append((np.ascontiguousarray(w_ih), b, np.ascontiguousarray(w_hh)))

    @staticmethod
    def parameter_shapes(speech_size: int, noise_size: int, pose_size: int,
                         hidden_size: int) -> dict[str, tuple[int, ...]]:
        """The state_dict keys and shapes of networks.Generator with these sizes."""
        half = hidden_size // 2
        shapes = {'i_fc.weight': (half if noise_size else hidden_size, speech_size),
                  'i_fc.bias': (half if noise_size else hidden_size,),
                  'o_fc.weight': (pose_size, 2 * hidden_size), 'o_fc.bias': (pose_size,)}
        if noise_size:
            shapes |= {'n_fc.weight': (half, noise_size), 'n_fc.bias': (half,)}
        for layer in range(2):
            for suffix in ('', '_reverse'):
                inputs = hidden_size if layer == 0 else 2 * hidden_size
                shapes |= {f'rnn.weight_ih_l{layer}{suffix}': (4 * hidden_size, inputs),
                           f'rnn.weight_hh_l{layer}{suffix}': (4 * hidden_size, hidden_size),
                           f'rnn.bias_ih_l{layer}{suffix}': (4 * hidden_size,),
                           f'rnn.bias_hh_l{layer}{suffix}': (4 * hidden_size,)}
        return shapes

    def __call__(self, speech: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Speech (T, B, speech_size) scaled, noise (T, B, noise_size) -> (T, B, pose_size)."""
        speech = np.asarray(speech, dtype=np.float32)
        w, b = self.i_fc
        x = _leaky_relu(speech @ w + b)
        if self.noise_size:
            if noise is None or np.shape(noise)[:2] != speech.shape[:2]:
                raise ValueError(f'noise must be (T, B, {self.noise_size}) like speech '
                                 f'{speech.shape[:2]}, got {None if noise is None else np.shape(noise)}')
            w, b = self.n_fc
            x = np.concatenate([x, _leaky_relu(np.asarray(noise, dtype=np.float32) @ w + b)], axis=-1)
        for layer in self.layers:
            x = self._bilstm_layer(x, *layer)
        w, b = self.o_fc
        return _leaky_relu(x) @ w + b

    def _bilstm_layer(self, x: np.ndarray, w_ih: np.ndarray, bias: np.ndarray,
                      w_hh: np.ndarray) -> np.ndarray:
        """One bidirectional layer; both directions advance in the same step (one matmul)."""
        steps, batch, _ = x.shape
        hidden = self.hidden_size
        projected = (x @ w_ih + bias).reshape(steps, batch, 2, 4 * hidden)
        # direction 0 reads t = 0..T-1, direction 1 reads t = T-1..0
        inputs = np.stack([projected[:, :, 0], projected[::-1, :, 1]], axis=1)  # (T, 2, B, 4H)
        h = np.zeros((2, batch, hidden), dtype=np.float32)
        c = np.zeros_like(h)
        out = np.empty((steps, 2, batch, hidden), dtype=np.float32)
        i, f, g = slice(0, hidden), slice(hidden, 2 * hidden), slice(2 * hidden, 3 * hidden)
        o = slice(3 * hidden, 4 * hidden)
        for t in range(steps):
            tanh = np.tanh(inputs[t] + h @ w_hh)               # (2, B, 4H)
            sig = tanh * 0.5 + 0.5                              # the i, f, o entries are sigmoids
            c = sig[..., f] * c + sig[..., i] * tanh[..., g]
            h = sig[..., o] * np.tanh(c)
            out[t] = h
        return np.concatenate([out[:, 0], out[::-1, 1]], axis=-1)   # (T, B, 2H)
