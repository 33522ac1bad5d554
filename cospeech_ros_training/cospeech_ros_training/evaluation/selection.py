"""Which training snapshot, with which Algorithm 1 chunk length F, to ship: chosen on dev only.

A GAN's iterates hop between modes, so no fixed iteration count is reliably good; the trainer
writes snapshots (model/train.py, `snapshot_every`) and this picks one by a criterion measured on
the dev split, never on test (docs/evaluation.md states it):

* the dev motion's KDE log-likelihood at one common bandwidth (`BANDWIDTH_CM`) under a density
  fitted on the candidate's generated dev motion (mean of `runs` draws): one bandwidth for every
  candidate, so a kernel switch cannot decide (docs/evaluation.md);
* on a synthetic corpus with its truth, only candidates whose dev mode shares are within total
  variation `MAX_MODE_TV` of the truth's qualify, or, when none is, those within
  `MODE_TV_TOLERANCE` of the lowest TV (the sampling noise of a TV on a few dev takes).

The highest KDE among the qualified wins. The other common bandwidths, the APD, the hand
height's slope on f0 and the beat strokes' mean size are reported beside it (not criteria), and
a baseline given is measured the same way, so "does it beat the baseline on dev" is a row of
the same table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cospeech_ros.model.bundle import ModelBundle, load_bundle
from cospeech_ros.model.generate import generate_poses
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.evaluation import metrics
from cospeech_ros_training.evaluation.known_answer import known_answer_metrics, load_truth, sample_metrics

BANDWIDTH_CM = 1.0
REPORTED_BANDWIDTHS_CM = (0.3, 1.0, 3.0)
MAX_MODE_TV = 0.10
MODE_TV_TOLERANCE = 0.05
CHUNK_FRAMES = (None, 20, 30, 40, 50, 60)      # None = one noise vector per take


def noise_schedules(pause_frames: int | None = None) -> tuple[tuple[int | None, int | None], ...]:
    """The noise schedules measured per snapshot, (F, P).

    Algorithm 1's fixed chunks at every F, and with `pause_frames` also chunks that start at
    phrase onsets after pauses of P frames (model/noise.py) at every F (at most F frames; None:
    one chunk per phrase).
    """
    fixed = tuple((f, None) for f in CHUNK_FRAMES)
    return fixed + (tuple((f, pause_frames) for f in CHUNK_FRAMES) if pause_frames else ())


@dataclass
class Candidate:
    label: str                    # the snapshot (<run>/<snapshot> in a pool of runs), 'baseline'
    path: str
    chunk_frames: int | None
    kde: dict[float, float]       # bandwidth (cm) -> mean dev log-likelihood per frame
    mode_tv: float | None = None  # None without a truth
    apd_cm: float | None = None
    f0_slope: float | None = None  # hand height on f0, cm/semitone: reported, not a criterion
    mode_shares: dict[str, float] | None = None     # reported beside the TV they make
    raised_height_sd_cm: float | None = None         # reported beside the f0 slope
    stroke_size_cm: float | None = None   # the strokes' mean size at intensity peaks: reported
    stroke_slope: float | None = None     # and its slope on the peak's intensity, cm/dB
    pause_frames: int | None = None   # chunks start at phrase onsets (None: fixed chunks)

    @property
    def schedule(self) -> str:
        """The noise schedule, as the table prints it: F, and P when chunks follow phrases."""
        f = '-' if self.chunk_frames is None else str(self.chunk_frames)
        return f if self.pause_frames is None else f'{f}/P{self.pause_frames}'

    @property
    def score(self) -> float:
        return self.kde[BANDWIDTH_CM]


@dataclass
class Selection:
    chosen: Candidate
    candidates: list[Candidate]
    baseline: Candidate | None = None
    dev_takes: list[str] = field(default_factory=list)
    references: list[Candidate] = field(default_factory=list)   # measured, never chosen
    # the truth's own known-answer metrics on dev (sample_metrics; empty without a truth)
    truth_metrics: dict = field(default_factory=dict)

    @property
    def beats_baseline(self) -> bool | None:
        """Above the baseline on dev at every reported bandwidth (None: no baseline given)."""
        if self.baseline is None:
            return None
        return all(self.chosen.kde[h] > self.baseline.kde[h] for h in REPORTED_BANDWIDTHS_CM)

    def as_dict(self) -> dict:
        def row(c: Candidate) -> dict:
            return {'label': c.label, 'path': c.path, 'chunk_frames': c.chunk_frames,
                    'pause_frames': c.pause_frames,
                    'kde': {f'{h:g}': v for h, v in c.kde.items()}, 'mode_tv': c.mode_tv,
                    'apd_cm': c.apd_cm, 'f0_slope': c.f0_slope, 'mode_shares': c.mode_shares,
                    'raised_height_sd_cm': c.raised_height_sd_cm,
                    'stroke_size_cm': c.stroke_size_cm, 'stroke_slope': c.stroke_slope}
        return {'criterion': f'max dev KDE log-likelihood at {BANDWIDTH_CM:g} cm among '
                             f'candidates with dev mode TV <= max({MAX_MODE_TV}, lowest TV + '
                             f'{MODE_TV_TOLERANCE})',
                'dev_takes': self.dev_takes, 'chosen': row(self.chosen),
                'baseline': row(self.baseline) if self.baseline else None,
                'beats_baseline': self.beats_baseline,
                'truth_f0_slope': self.truth_metrics.get('height_slope_cm_per_semitone'),
                'truth_mode_shares': self.truth_metrics.get('mode_shares'),
                'truth_raised_height_sd_cm': self.truth_metrics.get('raised_height_sd_cm'),
                'truth_stroke_size_cm': self.truth_metrics.get('stroke_size_cm'),
                'candidates': [row(c) for c in self.candidates],
                'references': [row(c) for c in self.references]}


class DevJudge:
    """Measures bundles on the dev split of a dataset (and its truth, when there is one)."""

    def __init__(self, dataset: Dataset, corpus: str | Path | None = None, runs: int = 3,
                 samples: int = 5, seed: int = 0) -> None:
        dev = dataset.indices('dev')
        if not dev:
            raise ValueError('the dataset has no dev takes: prepare it with --dev-fraction > 0 '
                             'to select a snapshot')
        self.names = [dataset.names[i] for i in dev]
        self.features = [dataset.features[i] for i in dev]
        self.real = np.concatenate([dataset.poses[i] for i in dev])
        self.runs, self.samples, self.seed = runs, samples, seed
        self.truth, self.truth_metrics = None, {}
        if corpus is not None and (Path(corpus) / 'truth' / 'meta.json').is_file():
            self.truth = load_truth(corpus, self.names)
            self.truth_metrics = sample_metrics(self.truth, {t.name: t.samples for t in self.truth})

    def measure(self, bundle: ModelBundle, label: str, chunk_frames: int | None,
                pause_frames: int | None = None) -> Candidate:
        kde = {h: [] for h in REPORTED_BANDWIDTHS_CM}
        for run in range(self.runs):
            seed = self.seed + 1000 * run
            fit = np.concatenate([generate_poses(bundle, f, seed + 7919 * i, chunk_frames,
                                                 pause_frames)
                                  for i, f in enumerate(self.features)])
            for h in kde:
                kde[h].append(metrics.kde_log_likelihood(fit, self.real, len(self.names),
                                                         bandwidth=h).mean)
        candidate = Candidate(label, bundle.path, chunk_frames,
                              {h: float(np.mean(v)) for h, v in kde.items()},
                              pause_frames=pause_frames)
        if self.truth is not None:
            by_name = dict(zip(self.names, self.features))
            generated = {t.name: np.stack([generate_poses(bundle, by_name[t.name], self.seed + k,
                                                          chunk_frames, pause_frames)
                                           for k in range(self.samples)]) for t in self.truth}
            known = known_answer_metrics(self.truth, generated)
            candidate.mode_tv = known['mode_total_variation']
            candidate.apd_cm = known['model']['apd_cm']
            candidate.f0_slope = known['model']['height_slope_cm_per_semitone']
            candidate.mode_shares = known['model']['mode_shares']
            candidate.raised_height_sd_cm = known['model']['raised_height_sd_cm']
            candidate.stroke_size_cm = known['model']['stroke_size_cm']
            candidate.stroke_slope = known['model']['stroke_slope_cm_per_db']
        return candidate


def pooled_label(run: str, label: str) -> str:
    """A snapshot's or a reference's label in a pool of runs: its run folder's name first."""
    return f'{run}/{label}'


def choose(candidates: list[Candidate]) -> Candidate:
    """The criterion of the module docstring."""
    if not candidates:
        raise ValueError('no candidates to choose from')
    measured = [c.mode_tv for c in candidates if c.mode_tv is not None]
    bound = max(MAX_MODE_TV, min(measured) + MODE_TV_TOLERANCE) if measured else 0.0
    qualified = [c for c in candidates if c.mode_tv is None or c.mode_tv <= bound]
    return max(qualified, key=lambda c: c.score)


def select_snapshot(dataset: Dataset, snapshots: list[str | Path], corpus=None,
                    baseline: str | Path | None = None, schedules=None,
                    runs: int = 3, progress=None,
                    references: dict[str, str | Path] | None = None) -> Selection:
    """Measure every (snapshot, (F, P)) on dev and choose; `progress` wraps an iterable (tqdm).

    `schedules`: the (F, P) pairs to try (default: noise_schedules(), Algorithm 1 at every F).

    Snapshots of several runs (e.g. seeds) compete as one pool, each labelled with its run.

    `references` ({label: bundle}) are measured with the chosen schedule beside the candidates (e.g.
    the last iterate without the weight average) and never chosen.
    """
    judge = DevJudge(dataset, corpus, runs)
    jobs = [(Path(s), schedule) for s in snapshots for schedule in schedules or noise_schedules()]
    pooled = len({path.parent.parent for path, _ in jobs}) > 1
    candidates = []
    bundles: dict[Path, ModelBundle] = {}
    for path, (f, pause) in (progress(jobs) if progress else jobs):
        bundle = bundles.setdefault(path, load_bundle(path))
        if not bundle.noise_size and (f, pause) != (None, None):
            continue              # a deterministic snapshot has no noise to schedule
        label = pooled_label(path.parent.parent.name, path.stem) if pooled else path.stem
        candidates.append(judge.measure(bundle, label, f, pause))
    reference = judge.measure(load_bundle(baseline), 'baseline', None) if baseline else None
    chosen = choose(candidates)
    others = [judge.measure(load_bundle(path), label, chosen.chunk_frames, chosen.pause_frames)
              for label, path in (references or {}).items()]
    return Selection(chosen, candidates, reference, judge.names, others, judge.truth_metrics)
