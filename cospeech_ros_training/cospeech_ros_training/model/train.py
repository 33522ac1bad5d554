"""Training: Algorithm 2 (simplified unrolled GAN), plain CGAN, and the deterministic baseline.

Whole sequences, batched: a batch is padded to its longest take, every loss is a per-frame loss
masked to the real frames (mean over each take's frames, then over the batch, as the authors'
per-sequence BCELoss), and real and fake poses go through D in one call. Padding never changes
a take's outputs (see networks.bilstm).

Under torchrun (WORLD_SIZE > 1) every process draws the same global batch and noise from the
same seed and trains on its own contiguous share of the takes; G and D are wrapped in
DistributedDataParallel, whose gradient all-reduce (mean) makes each step the single-process
step on the global batch (every loss is a mean over takes), so the weights stay identical on
every process and only rank 0 writes files.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import shutil
import time
import warnings
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
import torch.distributed.nn.functional as dist_nn
import torch.nn.functional as F
from cospeech_ros_sim.plotting import pyplot
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

from cospeech_ros.model.bundle import build_meta, save_bundle
from cospeech_ros.model.noise import chunk_index
from cospeech_ros.motion.skeleton import JOINT_NAMES
from cospeech_ros_training.data.dataset import Dataset, fit_scalers
from cospeech_ros_training.model.networks import Discriminator, Generator
from cospeech_ros_training.model.settings import TrainConfig

# what a branch (Trainer.branch_from) must share with the checkpoint it starts from; the
# variant too, unless the checkpoint is still in its warm start (G alone, D untouched), which is
# the same computation for both GANs, so they can share one (make model does)
BRANCH_MUST_MATCH = ('variant', 'noise_size', 'hidden_size', 'ema_decay')


def distributed() -> tuple[int, int]:
    """(rank, world size) of this process; (0, 1) when not under torchrun."""
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def init_distributed() -> None:
    """Join torchrun's process group when there is one (WORLD_SIZE > 1).

    NCCL on GPUs, gloo on CPUs.
    """
    import os

    if int(os.environ.get('WORLD_SIZE', '1')) <= 1 or dist.is_initialized():
        return
    if torch.cuda.is_available():
        torch.cuda.set_device(int(os.environ.get('LOCAL_RANK', '0')))
        dist.init_process_group('nccl')
    else:
        dist.init_process_group('gloo')


def shutdown_distributed() -> None:
    """Leave the process group before the interpreter exits.

    A gloo process group still alive at exit can abort the process ("terminate called without
    an active exception", SIGABRT) when its worker threads are torn down with the interpreter:
    seen here on a loaded machine, and pytorch/pytorch#190489.
    """
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def native_bf16(device: torch.device) -> bool:
    """Whether bfloat16 autocast runs on the device's own bf16 units.

    A CPU without AVX512-BF16 or AMX emulates it: on an AVX2-only EPYC a warm-start iteration
    took 10x (one draw) to 12x (six) as long as in fp32 (bench/bench_training.py shows it), so
    --bf16 there is a slowdown, not a speed-up.
    """
    if device.type == 'cuda':
        return torch.cuda.is_bf16_supported()
    checks = [getattr(torch.cpu, name, None) for name in ('_is_avx512_bf16_supported',
                                                           '_is_amx_tile_supported')]
    if not any(checks):
        return True            # this torch cannot tell: trust the flag
    return any(check() for check in checks if check)


def keep_freed_memory() -> bool:
    """Have glibc keep freed memory for reuse instead of handing it back to the kernel.

    A training step allocates and frees LSTM buffers of tens of MB. Above glibc's mmap
    threshold each one is mapped fresh, and its pages are faulted in and zeroed by the kernel
    on every step. That was a fifth (make model) to a third (one six-draw iteration) of the CPU
    time, as system time (bench/bench_training.py --allocator prints both). Raising the mmap
    and trim thresholds keeps the buffers in the heap for the next step; memory then stays at
    its peak, which a training process reaches in its first iteration anyway. Returns whether
    glibc took the settings (False off glibc, e.g. macOS or musl, where nothing changes).
    """
    import ctypes
    import sys

    if not sys.platform.startswith('linux'):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    m_trim_threshold, m_mmap_threshold, limit = -1, -3, 1 << 30     # <malloc.h>; 1 GiB
    return bool(mallopt(m_mmap_threshold, limit)) and bool(mallopt(m_trim_threshold, limit))


def resolve_device(name: str) -> torch.device:
    if name == 'auto':
        if torch.cuda.is_available():
            return torch.device('cuda', torch.cuda.current_device())
        return torch.device('cpu')
    device = torch.device(name)
    if device.type == 'cuda' and not torch.cuda.is_available():
        raise ValueError('--device cuda but no CUDA device is available; use --device cpu')
    return device


class SequenceBatcher:
    """Scaled takes on the device; samples padded, time-major batches with lengths.

    Takes are grouped by length into `buckets`; a batch comes from one group, chosen with
    probability proportional to its size, so every take is still drawn uniformly. With
    `shard = (rank, world)` the global batch is drawn and this process gets its share.
    `chunks`: each take's (T,) noise chunk numbers (model/noise.py's chunk_index) for
    phrase-aligned noise; None = the fixed chunks `noise` is asked for.
    """

    def __init__(self, speech: list[np.ndarray], poses: list[np.ndarray], device: torch.device,
                 rng: np.random.Generator, buckets: int = 1, shard: tuple[int, int] = (0, 1),
                 chunks: list[np.ndarray] | None = None) -> None:
        self.rank, self.world = shard
        self.chunks = chunks
        self._idx = np.zeros(0, dtype=np.int64)
        self._chunk_ids: np.ndarray | None = None    # (T, B) of the last global batch, with chunks
        self._steps = self._local_steps = self._batch = 0
        self.speech = [torch.as_tensor(s, dtype=torch.float32, device=device) for s in speech]
        self.poses = [torch.as_tensor(p, dtype=torch.float32, device=device) for p in poses]
        self.lengths = np.array([len(s) for s in speech])
        self.device = device
        self.rng = rng
        order = np.argsort(self.lengths, kind='stable')
        self.buckets = [b for b in np.array_split(order, max(1, min(buckets, len(order)))) if len(b)]
        self._bucket_p = np.array([len(b) for b in self.buckets]) / len(order)

    def local_size(self, batch_size: int) -> int:
        if batch_size % self.world:
            raise ValueError(f'batch size {batch_size} does not split over {self.world} '
                             f'processes: give a multiple of {self.world}')
        return batch_size // self.world

    def sample(self, batch_size: int, with_poses: bool = True):
        """A global batch of `batch_size` takes; returns this process's share of it."""
        bucket = self.buckets[self.rng.choice(len(self.buckets), p=self._bucket_p)] \
            if len(self.buckets) > 1 else self.buckets[0]
        idx = bucket[self.rng.integers(0, len(bucket), size=batch_size)]
        self._idx = idx
        self._steps, self._batch = int(self.lengths[idx].max()), batch_size
        if self.chunks is not None:    # padding frames stay in their take's last chunk
            self._chunk_ids = np.stack([np.pad(self.chunks[i], (0, self._steps - self.lengths[i]),
                                               mode='edge') for i in idx], 1)
        share = self.local_size(batch_size)
        idx = idx[self.rank * share:(self.rank + 1) * share]
        self._local_steps = int(self.lengths[idx].max())
        lengths = torch.as_tensor(self.lengths[idx], device=self.device)
        speech = torch.nn.utils.rnn.pad_sequence([self.speech[i] for i in idx])
        poses = torch.nn.utils.rnn.pad_sequence([self.poses[i] for i in idx]) if with_poses else None
        return speech, poses, lengths

    def noise(self, noise_size: int, chunk_frames: int = 0, draws: int = 1) -> torch.Tensor:
        """Noise for the last batch: (T, draws * B, noise), draw j of take b at column j * B + b.

        One vector per take, a fresh one every `chunk_frames`, or (with `chunks`) one per
        numbered chunk of each take. The global batch's noise is drawn and this process's
        columns and padded length are kept.
        """
        steps = self._steps
        share = self.local_size(self._batch)
        if self.chunks is not None:
            z = self.rng.standard_normal((int(self._chunk_ids.max()) + 1, draws, self._batch,
                                          noise_size))
            z = z[:, :, self.rank * share:(self.rank + 1) * share]
            local = self._local_ids()
            z = z[local[:, None, :], np.arange(draws)[None, :, None], np.arange(share)[None, None, :]]
            return torch.as_tensor(z.reshape(len(local), draws * share, noise_size),
                                   dtype=torch.float32, device=self.device)
        chunk = chunk_frames or steps
        chunks = -(-steps // chunk)
        z = self.rng.standard_normal((chunks, draws * self._batch, noise_size))
        z = z.reshape(chunks, draws, self._batch, noise_size)[
            :, :, self.rank * share:(self.rank + 1) * share].reshape(chunks, -1, noise_size)
        z = torch.as_tensor(z, dtype=torch.float32, device=self.device)
        return z.repeat_interleave(chunk, dim=0)[:self._local_steps]

    def _local_ids(self) -> np.ndarray:
        """The last batch's chunk numbers in this process's share, (local T, local B)."""
        share = self.local_size(self._batch)
        return self._chunk_ids[:self._local_steps, self.rank * share:(self.rank + 1) * share]

    def local_chunk_ids(self) -> torch.Tensor | None:
        """The last batch's (T, B) chunk numbers in this process's share (None: fixed chunks)."""
        if self.chunks is None:
            return None
        return torch.as_tensor(self._local_ids(), device=self.device)


# training settings added after bundles were shipped: in a bundle's header only when set
WRITTEN_ONLY_WHEN_SET = ('noise_pause_frames', 'variety_raised_cm', 'variety_velocity_weight',
                         'l1_lr_g')
HANDS = ('RightHand', 'LeftHand')
REST_PERCENTILE = 5.0
# how many more frames x hands than the closest a draw's raised hands may differ on (per frame
# of the chunk) and still be a winner: a hand that rises a frame or two later agrees
RAISED_STATE_TOLERANCE = 0.1


def raised_hand_thresholds(poses: list[np.ndarray], scaler, raised_cm: float
                           ) -> tuple[list[int], np.ndarray]:
    """The hands' height columns of a pose, and `raised_cm` above each hand's rest in scaled units.

    A hand's rest is its REST_PERCENTILE-th height over `poses` (unscaled (T, 33) takes).
    """
    columns = [3 * JOINT_NAMES.index(hand) + 1 for hand in HANDS]
    heights = np.concatenate(poses)[:, columns]
    threshold = np.asarray(scaler.data_min, dtype=np.float64).copy()
    threshold[columns] = np.percentile(heights, REST_PERCENTILE, axis=0) + raised_cm
    return columns, scaler.transform(threshold[None])[0, columns].astype(np.float32)


def frame_mask(steps: int, lengths: torch.Tensor) -> torch.Tensor:
    """(T, B) True on each take's real frames, False on the padding."""
    return torch.arange(steps, device=lengths.device).unsqueeze(1) < lengths.unsqueeze(0)


def masked_mean(per_frame: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """(T, B[, D]) per-frame losses -> mean over each take's real frames, then over the batch."""
    if per_frame.dim() == 3:
        per_frame = per_frame.mean(-1)
    mask = frame_mask(per_frame.shape[0], lengths).to(per_frame.dtype)
    return ((per_frame * mask).sum(0) / lengths.to(per_frame.dtype)).mean()


def _chunk_sums(per_frame: torch.Tensor, chunk_frames: int,
                chunk_ids: torch.Tensor | None) -> torch.Tensor:
    """(T, K, B) per-frame values -> (C, K, B) sums per noise chunk (numbered, or fixed)."""
    steps, draws, batch = per_frame.shape
    if chunk_ids is not None:
        index = chunk_ids.unsqueeze(1).expand(steps, draws, batch)
        return per_frame.new_zeros((int(chunk_ids.max()) + 1, draws, batch)).scatter_add(
            0, index, per_frame)
    chunk = chunk_frames or steps
    chunks = -(-steps // chunk)
    per_frame = F.pad(per_frame, (0, 0, 0, 0, 0, chunks * chunk - steps))
    return per_frame.view(chunks, chunk, draws, batch).sum(1)


def closest_draw_l1(fake: torch.Tensor, real: torch.Tensor, lengths: torch.Tensor, draws: int,
                    chunk_frames: int = 0, relaxation: float = 0.0,
                    chunk_ids: torch.Tensor | None = None,
                    states: tuple[torch.Tensor, torch.Tensor] | None = None,
                    state_tolerance: float = 0.0, velocity_weight: float = 0.0) -> torch.Tensor:
    """Best-of-K L1: fake (T, K*B, D) with draw j of take b at column j * B + b, real (T, B, D).

    Per chunk of `chunk_frames` (0 = the whole take), or per numbered chunk of `chunk_ids`
    (T, B), the draw nearest the real motion counts (with 1 - `relaxation`, the others with
    `relaxation` / (K - 1)); the result is the mean over each take's real frames, then over the
    batch.

    With `states` (the draws' and the real motion's discrete per-frame states, (T, K*B, S) and
    (T, B, S) of 0/1) the winners of a chunk are instead the draws whose states differ from the
    real one's on the fewest frames (within `state_tolerance` x the chunk's frames of the
    fewest), and their mean L1 counts: draws that agree on the state all learn the real motion
    given the speech, so the noise cannot pick what the speech determines.

    `velocity_weight` adds that many times the L1 of the frame-to-frame motion (frame t - 1
    to t, from the second frame on) to each frame's: a stroke is a few frames' dip that moves
    the pose little but its velocity much.
    """
    steps, batch = real.shape[0], real.shape[1]
    mask = frame_mask(steps, lengths).unsqueeze(1)                                # (T, 1, B)
    target = real.repeat(1, draws, 1)
    per_frame = (fake - target).abs().mean(-1)                                    # (T, K*B)
    if velocity_weight:
        motion = ((fake[1:] - fake[:-1]) - (target[1:] - target[:-1])).abs().mean(-1)
        per_frame = per_frame + velocity_weight * F.pad(motion, (0, 0, 1, 0))
    per_chunk = _chunk_sums(per_frame.view(steps, draws, batch) * mask, chunk_frames,
                            chunk_ids)                                            # (C, K, B)
    if states is not None:
        fake_state, real_state = states
        mismatch = (fake_state - real_state.repeat(1, draws, 1)).abs().sum(-1)
        mismatch = _chunk_sums(mismatch.view(steps, draws, batch) * mask, chunk_frames, chunk_ids)
        frames = _chunk_sums(mask.to(per_frame.dtype), chunk_frames, chunk_ids)   # (C, 1, B)
        winners = (mismatch <= mismatch.min(1, keepdim=True).values
                   + state_tolerance * frames).to(per_chunk.dtype)
        best = (per_chunk * winners).sum(1) / winners.sum(1)
    else:
        best = per_chunk.min(1).values
        if relaxation and draws > 1:
            others = (per_chunk.sum(1) - best) / (draws - 1)
            best = (1 - relaxation) * best + relaxation * others
    best = best.sum(0)                                                            # (B,)
    return (best / lengths.to(best.dtype)).mean()


def draw_mean_l1(fake: torch.Tensor, real: torch.Tensor, lengths: torch.Tensor,
                 draws: int) -> torch.Tensor:
    """L1 of the draws' mean: fake (T, K*B, D) laid out as for closest_draw_l1, real (T, B, D)."""
    steps, batch = real.shape[0], real.shape[1]
    mean = fake.view(steps, draws, batch, -1).mean(1)
    return masked_mean((mean - real).abs(), lengths)


def masked_cross_covariance(a: torch.Tensor, b: torch.Tensor, lengths: torch.Tensor,
                            reduce=None) -> torch.Tensor:
    """Cov(a, b) over the batch's real frames, pooled: a (T, B, I), b (T, B, J) -> (I, J).

    From the sums over the frames, which `reduce` (a differentiable all_reduce under torchrun)
    adds up over the processes: the covariance of the global batch, not a mean of the shards'.
    """
    mask = frame_mask(a.shape[0], lengths).to(a.dtype).unsqueeze(-1)
    sums = [mask.sum(), (a * mask).sum((0, 1)), (b * mask).sum((0, 1)),
            torch.einsum('tbi,tbj->ij', a * mask, b)]
    if reduce is not None:
        sums = [reduce(s) for s in sums]
    frames, sum_a, sum_b, sum_ab = sums
    return sum_ab / frames - torch.outer(sum_a / frames, sum_b / frames)


def cross_covariance_l1(fake: torch.Tensor, real: torch.Tensor, speech: torch.Tensor,
                        lengths: torch.Tensor, draws: int, reduce=None) -> torch.Tensor:
    """Mean over the draws of mean |Cov(speech, draw) - Cov(speech, real)|.

    fake (T, K*B, D) laid out as for closest_draw_l1, real (T, B, D), speech (T, B, S); `reduce`
    as for masked_cross_covariance.
    """
    steps, batch = real.shape[0], real.shape[1]
    target = masked_cross_covariance(speech, real, lengths, reduce)
    per_draw = fake.view(steps, draws, batch, -1)
    return torch.stack([(masked_cross_covariance(speech, per_draw[:, k], lengths, reduce) - target)
                        .abs().mean() for k in range(draws)]).mean()


def masked_bce(logits: torch.Tensor, target: float, lengths: torch.Tensor) -> torch.Tensor:
    per_frame = F.binary_cross_entropy_with_logits(
        logits.float(), torch.full_like(logits, target, dtype=torch.float32), reduction='none')
    return masked_mean(per_frame, lengths)



def snapshot_paths(run: Path) -> list[Path]:
    """A run folder's snapshots (--snapshot-every), oldest first."""
    return sorted((Path(run) / 'snapshots').glob('iteration-*.safetensors'))

class Trainer:
    """One training run; `run()` resumes from `out_dir/checkpoint.pt` when asked to."""

    def __init__(self, dataset: Dataset, config: TrainConfig, out_dir: str | Path,
                 progress: bool = True) -> None:
        self.config = config
        self.out_dir = Path(out_dir)
        self.progress = progress
        self.device = resolve_device(config.device)
        if self.device.type == 'cpu':
            keep_freed_memory()
        if config.bf16 and not native_bf16(self.device):
            warnings.warn(f'--bf16 on {self.device.type} without native bfloat16 (no AVX512-BF16 '
                          f'or AMX): autocast is emulated there and about 10x slower than fp32; '
                          f'leave --bf16 out on this machine (make model does: BF16=auto)',
                          stacklevel=2)
        self.dataset = dataset
        self.speech_scaler, self.pose_scaler = fit_scalers(dataset)
        train = dataset.indices('train')
        torch.manual_seed(config.seed)
        self.rng = np.random.default_rng(config.seed)
        self.rank, self.world = distributed()
        self.batcher = SequenceBatcher(
            [self.speech_scaler.transform(dataset.features[i]) for i in train],
            [self.pose_scaler.transform(dataset.poses[i]) for i in train], self.device, self.rng,
            config.length_buckets or max(1, len(train) // (2 * config.batch_size)),
            (self.rank, self.world),
            [chunk_index(dataset.features[i], config.noise_chunk_frames or None,
                         config.noise_pause_frames) for i in train]
            if config.noise_pause_frames else None)
        self.batcher.local_size(config.batch_size)      # fails early when it does not split
        if config.variety_raised_cm:
            self.raised_columns, self.raised_thresholds = raised_hand_thresholds(
                [dataset.poses[i] for i in train], self.pose_scaler, config.variety_raised_cm)
        noise = 0 if config.variant == 'deterministic' else config.noise_size
        self.G = Generator(noise_size=noise, hidden_size=config.hidden_size).to(self.device)
        betas = (config.beta1, config.beta2)
        self.opt_g = torch.optim.Adam(self.G.parameters(), lr=config.lr_g, betas=betas)
        self.G_ema = None
        if config.ema_decay:
            self.G_ema = torch.optim.swa_utils.AveragedModel(
                self.G, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(config.ema_decay),
                use_buffers=True)
        self.D = self.opt_d = None
        if config.variant != 'deterministic':
            self.D = Discriminator(hidden_size=config.hidden_size).to(self.device)
            self.opt_d = torch.optim.Adam(self.D.parameters(), lr=config.lr_d, betas=betas)
        # what the gradient steps call: the modules, or their DDP wrappers under torchrun
        # (self.G and self.D stay the plain modules: checkpoints and bundles have one layout)
        self.G_train, self.D_train = self.G, self.D
        if self.world > 1:
            self.G_train = DistributedDataParallel(self.G)
            if self.D is not None:
                self.D_train = DistributedDataParallel(self.D)
        self.iteration = 0
        self.history: list[dict] = []
        self.branched_from: dict | None = None   # branch_from's checkpoint, iteration, changes

    # -- one iteration -------------------------------------------------------------------------
    def _autocast(self):
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.config.bf16)

    def _d_step(self) -> tuple[float, float]:
        cfg = self.config
        speech, real, lengths = self.batcher.sample(cfg.batch_size)
        noise = self.batcher.noise(cfg.noise_size, cfg.noise_chunk_frames)
        with torch.no_grad(), self._autocast():
            fake = self.G(speech, noise, lengths)
        with self._autocast():
            logits = self.D_train(torch.cat([real, fake.to(real.dtype)], 1),
                                  torch.cat([speech, speech], 1), torch.cat([lengths, lengths]),
                                  logits=True)
        b = real.shape[1]
        loss_real = masked_bce(logits[:, :b], cfg.real_label, lengths)
        loss_fake = masked_bce(logits[:, b:], 0.0, lengths)
        self.opt_d.zero_grad(set_to_none=True)
        (loss_real + loss_fake).backward()
        self.opt_d.step()
        return self._mean_over_processes(loss_real.item(), loss_fake.item())

    def _mean_over_processes(self, *values: float) -> tuple[float, ...]:
        """Losses of the global batch for the log (each process has its share's)."""
        if self.world == 1:
            return values
        t = torch.tensor(values, dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return tuple((t / self.world).tolist())

    def _g_step(self, adversarial: bool = True) -> tuple[float, float | None]:
        """One G update; returns its loss and, with the variety loss, that term alone.

        Not `adversarial`: the variety loss alone (the warm start).
        """
        cfg = self.config
        draws = 1 if self.iteration < cfg.l1_warm_start_iterations else cfg.variety_samples
        speech, real, lengths = self.batcher.sample(
            cfg.batch_size, with_poses=cfg.variant == 'deterministic' or draws > 0)
        self.opt_g.zero_grad(set_to_none=True)
        variety = None
        with self._autocast():
            if cfg.variant == 'deterministic':
                loss = masked_mean((self.G_train(speech, None, lengths).float() - real).abs(),
                                   lengths)
            else:
                if draws:   # draw j of take b sits at column j * B + b
                    speech, lengths = speech.repeat(1, draws, 1), lengths.repeat(draws)
                noise = self.batcher.noise(cfg.noise_size, cfg.noise_chunk_frames, max(draws, 1))
                fake = self.G_train(speech, noise, lengths)
                if adversarial:
                    self.D.requires_grad_(False)
                    logits = self.D.logits(fake, speech, lengths)
                    self.D.requires_grad_(True)
        if cfg.variant != 'deterministic':
            loss = masked_bce(logits, 1.0, lengths) if adversarial else 0.0
            if draws:
                states = None
                if cfg.variety_raised_cm:
                    states = (self._raised(fake.detach().float()), self._raised(real))
                variety = closest_draw_l1(fake.float(), real, lengths[:real.shape[1]], draws,
                                          cfg.noise_chunk_frames, cfg.variety_relaxation,
                                          self.batcher.local_chunk_ids(), states,
                                          RAISED_STATE_TOLERANCE, cfg.variety_velocity_weight)
                loss = loss + cfg.variety_weight * variety
                if cfg.draw_mean_weight and draws > 1:
                    loss = loss + cfg.draw_mean_weight * draw_mean_l1(
                        fake.float(), real, lengths[:real.shape[1]], draws)
                if cfg.cross_covariance_weight:
                    batch = real.shape[1]
                    # (over the global batch: every process then has the same term, and DDP's
                    # mean of their gradients is its gradient)
                    reduce = dist_nn.all_reduce if self.world > 1 else None
                    loss = loss + cfg.cross_covariance_weight * cross_covariance_l1(
                        fake.float(), real, speech[:, :batch].float(), lengths[:batch], draws, reduce)
        loss.backward()
        self.opt_g.step()
        if self.G_ema is not None:
            self.G_ema.update_parameters(self.G)
        if variety is None:
            return self._mean_over_processes(loss.item())[0], None
        return self._mean_over_processes(loss.item(), variety.item())

    def _raised(self, poses: torch.Tensor) -> torch.Tensor:
        """(T, B, 33) scaled poses -> (T, B, 2): 1 where a hand is raised (variety_raised_cm)."""
        thresholds = torch.as_tensor(self.raised_thresholds, dtype=poses.dtype, device=poses.device)
        return (poses[..., self.raised_columns] > thresholds).to(poses.dtype)

    @property
    def shipped_generator(self) -> Generator:
        """What snapshots and the bundle hold: G's average when there is one, else G."""
        return self.G_ema.module if self.G_ema is not None else self.G

    @property
    def lr_g(self) -> float:
        """G's learning rate at this iteration: l1_lr_g in the one-draw warm start, else lr_g."""
        cfg = self.config
        if cfg.l1_lr_g and self.iteration < cfg.l1_warm_start_iterations:
            return cfg.l1_lr_g
        return cfg.lr_g

    def step(self) -> dict:
        cfg = self.config
        start = time.perf_counter()
        row = {'iteration': self.iteration + 1}
        for group in self.opt_g.param_groups:
            group['lr'] = self.lr_g
        if cfg.variant == 'deterministic':
            row['g_loss'] = self._g_step()[0]
        elif self.iteration < cfg.pretrain_iterations:
            row['g_loss'], row['variety_l1'] = self._g_step(adversarial=False)
        else:
            row['d_real'], row['d_fake'] = self._d_step()
            unroll = cfg.unroll_steps if cfg.variant == 'unrolled' else 0
            backup = None
            if unroll and cfg.restore_discriminator:
                backup = (copy.deepcopy(self.D.state_dict()), copy.deepcopy(self.opt_d.state_dict()))
            for _ in range(unroll):
                self._d_step()
            row['g_loss'], variety = self._g_step()
            if variety is not None:
                row['variety_l1'] = variety
            if backup is not None:
                self.D.load_state_dict(backup[0])
                self.opt_d.load_state_dict(backup[1])
        self.iteration += 1
        row['seconds'] = time.perf_counter() - start
        self.history.append(row)
        return row

    # -- persistence ---------------------------------------------------------------------------
    def save_checkpoint(self) -> Path:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        state = {
            'config': dataclasses.asdict(self.config),
            'iteration': self.iteration,
            'G': self.G.state_dict(), 'opt_g': self.opt_g.state_dict(),
            'G_ema': self.G_ema.state_dict() if self.G_ema is not None else {},
            'D': self.D.state_dict() if self.D else {},
            'opt_d': self.opt_d.state_dict() if self.opt_d else {},
            'torch_rng': torch.get_rng_state(),
            'numpy_rng': self.rng.bit_generator.state,
            'history': self.history,
            'branched_from': self.branched_from,
        }
        path = self.out_dir / 'checkpoint.pt'
        tmp = path.with_suffix('.tmp')
        torch.save(state, tmp)
        tmp.replace(path)   # never leave a half-written checkpoint
        self.write_losses()
        return path

    def load_checkpoint(self) -> bool:
        """Resume from out_dir/checkpoint.pt (False: there is none); the settings must match."""
        path = self.out_dir / 'checkpoint.pt'
        if not path.is_file():
            return False
        state = torch.load(path, map_location=self.device, weights_only=True)
        diff = self._settings_diff(state, ignore=('iterations', 'device'))
        if diff:
            raise ValueError(f'{path} was trained with other settings {diff} (saved, now); '
                             f'use another output folder or the same settings')
        self._load_state(state)
        self.branched_from = state.get('branched_from')
        return True

    def branch_from(self, checkpoint: str | Path) -> None:
        """Start from another run's checkpoint and train on with this run's settings.

        Its weights, optimisers, RNGs, iteration and losses are taken (e.g. to add a loss term
        from there on), so an ablation of a later phase reruns only that phase. The networks
        must have the same shapes; the learning rates are this run's.
        """
        path = Path(checkpoint)
        if not path.is_file():
            raise ValueError(f'{path}: no such checkpoint (a cospeech-train output folder\'s '
                             f'checkpoint.pt, or checkpoints/iteration-N.pt of a run trained '
                             f'with --keep-checkpoint N)')
        state = torch.load(path, map_location=self.device, weights_only=True)
        shapes = self._settings_diff(state, keep=BRANCH_MUST_MATCH)
        saved_pretrain = state['config'].get('pretrain_iterations', 0)
        if ('variant' in shapes and state['iteration'] <= saved_pretrain
                and 'deterministic' not in shapes['variant']):
            del shapes['variant']      # a GAN's warm start: D has not been trained yet
        if shapes:
            raise ValueError(f'{path} has other networks {shapes} (saved, now): a branch keeps '
                             f'{", ".join(BRANCH_MUST_MATCH)} (the GAN variant may change only '
                             f'from a checkpoint inside the warm start)')
        if state['iteration'] > self.config.iterations:
            raise ValueError(f'{path} is at iteration {state["iteration"]}, past --iterations '
                             f'{self.config.iterations}')
        self._load_state(state)
        for opt, lr in ((self.opt_g, self.lr_g), (self.opt_d, self.config.lr_d)):
            for group in (opt.param_groups if opt is not None else []):
                group['lr'] = lr
        self.branched_from = {'checkpoint': str(path), 'iteration': state['iteration'],
                              'changed': self._settings_diff(state, ignore=('iterations',
                                                                            'device'))}

    def _settings_diff(self, state: dict, ignore=(), keep=None) -> dict:
        # settings added since a checkpoint was written take their defaults
        saved = dataclasses.asdict(TrainConfig()) | state['config']
        current = dataclasses.asdict(self.config)
        names = [k for k in (keep or current) if k not in ignore]
        return {k: (saved.get(k), current[k]) for k in names if saved.get(k) != current[k]}

    def _load_state(self, state: dict) -> None:
        self.G.load_state_dict(state['G'])
        self.opt_g.load_state_dict(state['opt_g'])
        if self.G_ema is not None:
            self.G_ema.load_state_dict(state['G_ema'])
        if self.D is not None:
            self.D.load_state_dict(state['D'])
            self.opt_d.load_state_dict(state['opt_d'])
        torch.set_rng_state(state['torch_rng'])
        self.rng.bit_generator.state = state['numpy_rng']
        self.iteration = state['iteration']
        self.history = list(state['history'])

    def write_losses(self) -> None:
        if not self.history:
            return
        keys = list(dict.fromkeys(k for row in self.history for k in row))
        with (self.out_dir / 'losses.csv').open('w', newline='') as f:
            writer = csv.DictWriter(f, keys)
            writer.writeheader()
            writer.writerows(self.history)

    def plot_losses(self) -> Path:
        plt = pyplot()

        fig, ax = plt.subplots(figsize=(8, 4), dpi=100)
        its = [r['iteration'] for r in self.history]
        for key in ('d_real', 'd_fake', 'g_loss', 'variety_l1'):
            if key in self.history[0]:
                ax.plot(its, [r[key] for r in self.history], label=key, lw=1)
        ax.set_xlabel('iteration')
        ax.set_ylabel('L1 loss' if self.config.variant == 'deterministic' else 'BCE')
        ax.set_title(f'{self.config.variant} training')
        ax.legend()
        ax.grid(alpha=0.3)
        path = self.out_dir / 'losses.png'
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
        return path

    def export_bundle(self, path: str | Path | None = None) -> Path:
        path = Path(path) if path else self.out_dir / 'model.safetensors'
        kind = 'deterministic' if self.config.variant == 'deterministic' else 'cgan'
        training = dataclasses.asdict(self.config) | {'iterations_done': self.iteration,
                                                      'weights': 'ema' if self.G_ema else 'last'}
        for option in WRITTEN_ONLY_WHEN_SET:
            # a bundle trained without the option stays the very file it was before the option
            # existed (the shipped bundles are make model's, byte for byte)
            if not training[option]:
                del training[option]
        if self.branched_from:
            training['branched_from'] = self.branched_from
        provenance = {'dataset': self.dataset.provenance.get('settings', {}),
                      'train_takes': len(self.dataset.indices('train')),
                      'train_frames': int(self.batcher.lengths.sum()),
                      'dataset_takes': [t.get('name') for t in
                                        self.dataset.provenance.get('takes', [])][:2000]}
        generator = self.shipped_generator
        save_bundle(path, generator, self.speech_scaler, self.pose_scaler,
                    build_meta(kind, generator, training, provenance, self.dataset.bone_lengths()))
        return path

    def snapshot_path(self, iteration: int) -> Path:
        return self.out_dir / 'snapshots' / f'iteration-{iteration:05d}.safetensors'

    def snapshots(self) -> list[Path]:
        return snapshot_paths(self.out_dir)

    def kept_checkpoint_path(self, iteration: int) -> Path:
        return self.out_dir / 'checkpoints' / f'iteration-{iteration:05d}.pt'

    def run(self, resume: bool = False, branch: str | Path | None = None,
            keep: tuple[int, ...] = ()) -> Path:
        """Train to `iterations`; returns the bundle's path (written by rank 0 only).

        `branch`: a checkpoint to start from when there is nothing to resume (branch_from).
        `keep`: iterations whose checkpoint is also kept, in checkpoints/ (to branch from).
        """
        if resume and self.load_checkpoint():
            if self.rank == 0:
                print(f'resumed {self.config.variant} from iteration {self.iteration}')
        elif branch is not None:
            self.branch_from(branch)
            if self.rank == 0:
                print(f'branched {self.config.variant} from {branch} at iteration {self.iteration}')
        writes = self.rank == 0
        bar = tqdm(total=self.config.iterations, initial=self.iteration, desc=self.config.variant,
                   unit='it', disable=not self.progress or not writes)
        while self.iteration < self.config.iterations:
            row = self.step()
            bar.update(1)
            bar.set_postfix({k: f'{v:.3f}' for k, v in row.items() if k.endswith(('loss', 'real',
                                                                                   'fake'))})
            if not writes:
                continue
            if self.config.snapshot_every and self.iteration % self.config.snapshot_every == 0:
                self.export_bundle(self.snapshot_path(self.iteration))
            if self.iteration % self.config.checkpoint_every == 0 or self.iteration in keep:
                path = self.save_checkpoint()
                if self.iteration in keep:
                    self.kept_checkpoint_path(self.iteration).parent.mkdir(exist_ok=True)
                    shutil.copyfile(path, self.kept_checkpoint_path(self.iteration))
        bar.close()
        if not writes:
            return self.out_dir / 'model.safetensors'
        self.save_checkpoint()
        self.plot_losses()
        return self.export_bundle()
