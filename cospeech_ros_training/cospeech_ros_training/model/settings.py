"""Training settings (Table 1 of the paper unless noted), apart from the training code.

`cospeech-train --help` reads them without importing PyTorch.
"""

from __future__ import annotations

from dataclasses import dataclass

VARIANTS = ('unrolled', 'cgan', 'deterministic')


@dataclass
class TrainConfig:
    """Table 1 of the paper unless noted."""

    variant: str = 'unrolled'          # unrolled = Algorithm 2; cgan = no unrolling; deterministic
    iterations: int = 2000
    batch_size: int = 32
    lr_g: float = 1e-4
    lr_d: float = 1e-4
    beta1: float = 0.9
    beta2: float = 0.999
    unroll_steps: int = 10
    # Algorithm 2 restores D after the unrolled steps. The authors' train.py keeps a
    # `D.state_dict()` that aliases the live tensors, so its "restore" is a no-op and D simply
    # takes 1 + unroll_steps steps per G step; False reproduces that.
    restore_discriminator: bool = True
    # D's target for real frames; < 1 is one-sided label smoothing (Salimans et al. 2016), which
    # keeps an over-confident D from starving G of gradient. Not in the paper: 1.0 = Table 1.
    real_label: float = 1.0
    # Variety loss (Gupta et al. 2018, Social GAN): G draws `variety_samples` noise vectors per
    # take and the L1 error of the closest draw to the real motion is added to G's loss with
    # `variety_weight`. A draw is only pulled toward the real motion when it is the nearest, so
    # the draws spread over the modes instead of collapsing onto one (docs/notes.md). Not
    # in the paper: 0 = Table 1.
    variety_samples: int = 0
    variety_weight: float = 1.0
    # Relaxed winner-takes-all (Rupprecht et al. 2017): per chunk the closest draw's L1 counts
    # with 1 - eps and every other draw's with eps / (K - 1). With the hard minimum a draw that
    # won the high-f0 phrases never sees a low-f0 one, so draws can split by hand height instead
    # of following f0 (docs/notes.md); eps gives every draw a small pull toward every
    # target. 0 = the hard minimum (Social GAN).
    variety_relaxation: float = 0.0
    # Winners by raised hands (ours, not in the paper): > 0 = per chunk the winners are the draws
    # whose hands are raised (more than this many cm above their rest) on the same frames as
    # the real motion's, or on the fewest others, and their mean L1 counts. With the plain
    # minimum, draws that raise the same hands split the hold heights between them, so the
    # noise picks a height the speech's f0 sets (docs/notes.md); here every draw that raises
    # the real motion's hands is pulled onto its height, and the noise picks only which hands
    # rise. On the benchmark it did not make the heights follow f0 (docs/notes.md). 0 = the
    # closest draw by the whole pose (Social GAN).
    variety_raised_cm: float = 0.0
    # Velocity in the variety loss (ours, not in the paper): each frame's L1 gets this many times
    # the L1 of its frame-to-frame motion added, for choosing the closest draw and in its loss.
    # The strokes on the intensity peaks are dips of a few frames that the pose L1 hardly sees
    # (no model makes them, docs/notes.md); their velocity is large. On the benchmark it did not
    # make strokes either. 0 = off.
    variety_velocity_weight: float = 0.0
    # Draw-mean loss (ours, not in the paper): the L1 error of the mean of those draws, with
    # this weight. The closest-draw term lets the noise choose a draw's hand height, so G can
    # ignore f0 (docs/notes.md: no GAN follows it); the draws' mean is pulled onto the
    # real motion as the L1 baseline's single output is (it follows f0), while the draws may
    # still spread around it. 0 = off.
    draw_mean_weight: float = 0.0
    # Cross-covariance loss (ours, not in the paper): the mean |Cov(speech, draw) - Cov(speech,
    # real motion)| over the batch's frames (standardized features and poses, 6 x 33 entries),
    # averaged over the draws, with this weight. Best-of-K lets a set of draws that ignore the
    # speech cover the real motion (a draw per hand height), so the f0 relation erodes as the
    # draws spread (docs/notes.md); this holds every draw, winner or not, to the real
    # motion's linear relation to the prosody, a batch statistic that leaves the draws free to
    # differ from each other and from the take's own motion. 0 = off.
    cross_covariance_weight: float = 0.0
    # Training noise: 0 = one vector per take, replicated over its frames (Algorithm 2); N > 0 =
    # a fresh vector every N frames, as Algorithm 1 draws them at generation (there with
    # p = 0.5 of keeping the last). With the variety loss the closest draw is then chosen per
    # N-frame chunk, so one take's phrases can each find their own mode. Not in the paper.
    noise_chunk_frames: int = 0
    # Phrase-aligned training noise: P > 0 = a chunk also starts at each phrase onset (the
    # first voiced frame after P unvoiced ones, model/noise.py's chunk_index, as generation
    # with pause_frames = P cuts them), so a fresh vector and the variety loss's closest draw
    # go with each phrase, as the benchmark's teacher picks a gesture mode per phrase; chunks
    # are then at most noise_chunk_frames long (0: no limit). 0 = fixed chunks. Not in the paper.
    noise_pause_frames: int = 0
    # Warm start: the first N iterations train G alone on the variety loss (the closest of
    # `variety_samples` draws, per noise chunk; no D). That is multiple-choice learning: the
    # draws learn the modes and how each follows the prosody within minutes, as the L1 baseline
    # does, before the adversarial game sets how often each mode is drawn. Not in the paper: 0.
    pretrain_iterations: int = 0
    # The first N iterations of that warm start draw one noise vector per take: G's loss is the
    # L1 baseline's (with noise it cannot use yet), so the speech has to explain the motion
    # before the draws may (ours, not in the paper). With several draws from the start the
    # noise picks the hand heights and no GAN follows f0, and the L1 baseline itself needs
    # about 800 iterations to (docs/notes.md). 0 = off.
    l1_warm_start_iterations: int = 0
    # G's learning rate in those one-draw iterations (ours, not in the paper): 0 = lr_g. That
    # phase is plain regression on the L1 objective; on a corpus large enough that G cannot
    # learn each take's motion by heart, a rate above the GAN's fits the strokes and the f0
    # relation within its iterations (docs/notes.md). The rate is lr_g from the first
    # iteration with several draws on.
    l1_lr_g: float = 0.0
    # G's weights averaged over iterations (Yazici et al. 2019): ema = decay * ema + (1 - decay)
    # * G after every G step; the average is what snapshots and model.safetensors hold. A GAN's
    # last iterate oscillates around the game's solution; the average sits nearer it. 0 = off.
    ema_decay: float = 0.0
    # Every N iterations G (its average with ema_decay) is written to snapshots/ for selection
    # on the dev split (model/selection.py). 0 = none.
    snapshot_every: int = 0
    noise_size: int = 10
    hidden_size: int = 128
    seed: int = 0
    device: str = 'auto'               # auto = cuda when available, else cpu
    bf16: bool = False                 # bfloat16 autocast for the forward passes
    checkpoint_every: int = 10
    # Batches are drawn from groups of takes of similar length (each take still equally likely)
    # to cut padding. 0 = automatic: one group per 2 batches' worth of takes; 1 = the paper's
    # uniform sampling.
    length_buckets: int = 0

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f'variant must be one of {VARIANTS}, got {self.variant!r}')
        if self.length_buckets < 0:
            raise ValueError(f'length_buckets must be >= 0, got {self.length_buckets}')
        for name in ('iterations', 'batch_size', 'checkpoint_every', 'hidden_size'):
            if getattr(self, name) < 1:
                raise ValueError(f'{name} must be >= 1, got {getattr(self, name)}')
        if not 0.5 < self.real_label <= 1.0:
            raise ValueError(f'real_label must be in (0.5, 1], got {self.real_label}')
        if self.variety_samples < 0 or self.variety_weight < 0:
            raise ValueError(f'variety_samples and variety_weight must be >= 0, got '
                             f'{self.variety_samples} and {self.variety_weight}')
        if self.noise_chunk_frames < 0:
            raise ValueError(f'noise_chunk_frames must be >= 0, got {self.noise_chunk_frames}')
        if self.noise_pause_frames < 0:
            raise ValueError(f'noise_pause_frames must be >= 0, got {self.noise_pause_frames}')
        if not 0 <= self.variety_relaxation < 1:
            raise ValueError(f'variety_relaxation must be in [0, 1), got {self.variety_relaxation}')
        if self.variety_raised_cm < 0 or (self.variety_raised_cm and self.variety_relaxation):
            raise ValueError(f'variety_raised_cm must be >= 0 and cannot go with '
                             f'variety_relaxation, got {self.variety_raised_cm} with '
                             f'{self.variety_relaxation}')
        if self.variety_velocity_weight < 0:
            raise ValueError(f'variety_velocity_weight must be >= 0, got '
                             f'{self.variety_velocity_weight}')
        if self.draw_mean_weight < 0 or (self.draw_mean_weight and self.variety_samples < 2):
            raise ValueError(f'draw_mean_weight must be >= 0 and needs variety_samples >= 2, '
                             f'got {self.draw_mean_weight} with {self.variety_samples}')
        if self.cross_covariance_weight < 0 or (self.cross_covariance_weight
                                                and not self.variety_samples):
            raise ValueError(f'cross_covariance_weight must be >= 0 and needs variety_samples >= 1 '
                             f'(the draws it holds to the real motion), got '
                             f'{self.cross_covariance_weight} with {self.variety_samples}')
        if self.variety_samples and self.variant == 'deterministic':
            raise ValueError('the variety loss needs noise: use it with --variant unrolled or cgan')
        if self.unroll_steps < 0:
            raise ValueError(f'unroll_steps must be >= 0, got {self.unroll_steps}')
        if self.pretrain_iterations < 0 or self.snapshot_every < 0:
            raise ValueError(f'pretrain_iterations and snapshot_every must be >= 0, got '
                             f'{self.pretrain_iterations} and {self.snapshot_every}')
        if self.pretrain_iterations and not self.variety_samples:
            raise ValueError('pretraining trains the variety loss: give --variety-samples too')
        if not 0 <= self.l1_warm_start_iterations <= self.pretrain_iterations:
            raise ValueError(f'l1_warm_start_iterations must be in [0, pretrain_iterations = '
                             f'{self.pretrain_iterations}] (they are the first of the warm start), '
                             f'got {self.l1_warm_start_iterations}')
        if self.l1_lr_g < 0 or (self.l1_lr_g and not self.l1_warm_start_iterations):
            raise ValueError(f'l1_lr_g must be >= 0 and needs l1_warm_start_iterations (the '
                             f'iterations it is the rate of), got {self.l1_lr_g} with '
                             f'{self.l1_warm_start_iterations}')
        if not 0.0 <= self.ema_decay < 1.0:
            raise ValueError(f'ema_decay must be in [0, 1), got {self.ema_decay}')
