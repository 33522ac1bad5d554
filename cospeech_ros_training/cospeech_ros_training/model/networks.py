"""Generator and Discriminator (Table 2 and the authors' models.py), time-major (T, B, D).

Parameter names and shapes are the authors' (`i_fc`, `n_fc`, `o_fc`, `rnn`), so their released
checkpoint loads without renaming. Batches of unequal lengths are padded at the end; the
backward direction of each bi-LSTM layer then runs on every sequence reversed within its own
length, so a padded sequence gets exactly the outputs it gets alone (plain padding would let
the backward pass start in the padding) while keeping the fast dense LSTM kernels
(pack_padded_sequence is several times slower on CPU).
"""

from __future__ import annotations

import functools

import torch
import torch.nn.functional as F
from torch import nn
from torch.func import functional_call

from cospeech_ros.model.inference import LEAK


def _reverse_within_length(x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Reverse each sequence t < L_b of a (T, B, D) tensor; padding stays at the end."""
    steps = torch.arange(x.shape[0], device=x.device).unsqueeze(1)           # (T, 1)
    lengths = lengths.to(x.device).unsqueeze(0)                               # (1, B)
    index = torch.where(steps < lengths, lengths - 1 - steps, steps)          # (T, B)
    return x.gather(0, index.unsqueeze(-1).expand_as(x))


def bilstm(lstm: nn.LSTM, x: torch.Tensor, lengths: torch.Tensor | None = None) -> torch.Tensor:
    """Run a bidirectional nn.LSTM on (T, B, D); `lengths` (B,) marks end padding."""
    if lengths is None or bool((lengths == x.shape[0]).all()):
        return lstm(x)[0]
    names = ('weight_ih', 'weight_hh', 'bias_ih', 'bias_hh')
    out = x
    for layer in range(lstm.num_layers):
        one_layer = _single_layer(out.shape[-1], lstm.hidden_size)
        fwd = {f'{n}_l0': getattr(lstm, f'{n}_l{layer}') for n in names}
        bwd = {f'{n}_l0': getattr(lstm, f'{n}_l{layer}_reverse') for n in names}
        forward = functional_call(one_layer, fwd, (out,))[0]
        backward = functional_call(one_layer, bwd, (_reverse_within_length(out, lengths),))[0]
        out = torch.cat([forward, _reverse_within_length(backward, lengths)], dim=-1)
    return out


@functools.cache
def _single_layer(input_size: int, hidden_size: int) -> nn.LSTM:
    """A parameter-less stand-in through which one direction of one layer is called."""
    return nn.LSTM(input_size, hidden_size, num_layers=1)


class Generator(nn.Module):
    """G: FC speech 6->64 and FC noise 10->64 (leaky ReLU) -> 2-layer bi-LSTM 128 -> FC 256->33.

    `noise_size = 0` is the deterministic baseline: the same bi-LSTM with speech FC 6->128.
    """

    def __init__(self, speech_size: int = 6, noise_size: int = 10, pose_size: int = 33,
                 hidden_size: int = 128) -> None:
        super().__init__()
        self.speech_size, self.noise_size, self.pose_size = speech_size, noise_size, pose_size
        self.hidden_size = hidden_size
        half = hidden_size // 2
        self.i_fc = nn.Linear(speech_size, half if noise_size else hidden_size)
        if noise_size:
            self.n_fc = nn.Linear(noise_size, half)
        self.o_fc = nn.Linear(2 * hidden_size, pose_size)
        self.rnn = nn.LSTM(hidden_size, hidden_size, num_layers=2, bidirectional=True)

    def forward(self, speech: torch.Tensor, noise: torch.Tensor | None = None,
                lengths: torch.Tensor | None = None) -> torch.Tensor:
        """Speech (T, B, 6), noise (T, B, 10) per frame (replicate it for one vector) -> (T, B, 33)."""
        x = F.leaky_relu(self.i_fc(speech), LEAK)
        if self.noise_size:
            if noise is None or noise.shape[:2] != speech.shape[:2]:
                raise ValueError(f'noise must be (T, B, {self.noise_size}) like speech '
                                 f'{tuple(speech.shape[:2])}, got '
                                 f'{None if noise is None else tuple(noise.shape)}')
            x = torch.cat([x, F.leaky_relu(self.n_fc(noise), LEAK)], dim=-1)
        x = F.leaky_relu(bilstm(self.rnn, x, lengths), LEAK)
        return self.o_fc(x)


class Discriminator(nn.Module):
    """D: FC pose 33->64 and FC speech 6->64 -> 2-layer bi-LSTM 128 -> FC 256->1 -> sigmoid per frame."""

    def __init__(self, pose_size: int = 33, speech_size: int = 6, hidden_size: int = 128) -> None:
        super().__init__()
        half = hidden_size // 2
        self.i_fc = nn.Linear(pose_size, half)
        self.c_fc = nn.Linear(speech_size, half)
        self.rnn = nn.LSTM(hidden_size, hidden_size, num_layers=2, bidirectional=True)
        self.o_fc = nn.Linear(2 * hidden_size, 1)

    def logits(self, pose: torch.Tensor, speech: torch.Tensor,
               lengths: torch.Tensor | None = None) -> torch.Tensor:
        """(T, B, 1) pre-sigmoid scores (BCE-with-logits is the numerically safe loss)."""
        x = torch.cat([F.leaky_relu(self.i_fc(pose), LEAK), F.leaky_relu(self.c_fc(speech), LEAK)],
                      dim=-1)
        return self.o_fc(bilstm(self.rnn, x, lengths))

    def forward(self, pose, speech, lengths=None, logits: bool = False):
        """Probabilities per frame, or with `logits` the pre-sigmoid scores.

        (DistributedDataParallel wraps forward only, so the D step calls this.)
        """
        scores = self.logits(pose, speech, lengths)
        return scores if logits else torch.sigmoid(scores)


def generator_of_bundle(path: str) -> Generator:
    """The torch Generator holding a bundle file's weights (for comparisons with the NumPy one)."""
    import json

    import safetensors.numpy

    tensors = safetensors.numpy.load_file(str(path))
    with safetensors.safe_open(str(path), framework='np') as f:
        m = json.loads(f.metadata()['cospeech_bundle'])['model']
    G = Generator(m['speech_size'], m['noise_size'], m['pose_size'], m['hidden_size'])
    G.load_state_dict({k[len('generator.'):]: torch.from_numpy(v) for k, v in tensors.items()
                       if k.startswith('generator.')})
    return G.eval()
