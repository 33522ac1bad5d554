"""scripts/make_model.sh end to end, twice with one seed: the same bundles and the same choice.

The recipe as `make model` runs it (corpus, dataset, the baseline beside the shared warm start,
the unrolled run beside the plain CGAN, both dev selections, the default chosen), on a small
corpus and a few iterations of each phase, in a copy of the repository's layout so that the
shipped bundles are not touched.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from cospeech_ros_training.synth.corpus import CorpusSettings, build_corpus
from safetensors.numpy import load_file

from cospeech_ros.model.bundle import read_meta

REPO = Path(__file__).resolve().parents[2]
# a few iterations of every phase; snapshots every 2, so each GAN has one after its warm start
TINY = {'DET_ITERATIONS': '6', 'L1_WARM': '2', 'PRETRAIN': '2', 'CGAN_ITERATIONS': '6',
        'UNROLLED_ITERATIONS': '6', 'SNAPSHOT_EVERY': '2', 'VARIETY': '2', 'SEED': '0'}


@pytest.fixture(scope='module')
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp('corpus') / 'corpus'
    # 28 utterances (takes 20 … 47): take 46 is the first whose name hashes into the dev split
    build_corpus(root, CorpusSettings(utterances=28, samples=2, seed=3), workers=2, progress=False)
    return root


def make_model(tree: Path, corpus: Path, **settings: str) -> subprocess.CompletedProcess:
    (tree / 'scripts').mkdir(parents=True)
    shutil.copy(REPO / 'scripts' / 'make_model.sh', tree / 'scripts')
    (tree / 'cospeech_ros' / 'cospeech_ros' / 'models').mkdir(parents=True)
    shutil.copytree(corpus, tree / 'out' / 'model' / 'corpus')    # the script keeps a corpus it finds
    env = {k: v for k, v in os.environ.items()
           if k not in ('OUT', 'CGAN_SEEDS', 'DEFAULT', 'CORPUS_SEED', 'MODELS')}
    return subprocess.run(['bash', str(tree / 'scripts' / 'make_model.sh')], cwd=tree,
                          env=env | TINY | settings, capture_output=True, text=True, timeout=1200)


def test_two_runs_with_one_seed_write_the_same_bundles_and_make_the_same_choice(corpus, tmp_path):
    runs = [tmp_path / name for name in ('first', 'second')]
    # the second run writes its bundles elsewhere (MODELS), as a spread run does
    models = [runs[0] / 'cospeech_ros' / 'cospeech_ros' / 'models', tmp_path / 'second_models']
    for tree, settings in zip(runs, ({}, {'MODELS': str(models[1])})):
        result = make_model(tree, corpus, **settings)
        assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
        assert 'beats the baseline on dev and ships' in result.stdout
    assert not list((runs[1] / 'cospeech_ros' / 'cospeech_ros' / 'models').iterdir())
    for name in ('default.safetensors', 'baseline.safetensors'):
        first, second = (load_file(m / name) for m in models)
        assert sorted(first) == sorted(second)
        for key in first:                               # every weight and scaler, bit for bit
            np.testing.assert_array_equal(first[key], second[key], err_msg=f'{name}: {key}')
        meta = [read_meta(m / name) for m in models]
        assert meta[0].get('generation') == meta[1].get('generation')   # snapshot, F and P
        assert meta[0]['training'].get('seed') == meta[1]['training'].get('seed') == 0
    for selected in ('cgan', 'unrolled'):
        evidence = [json.loads((tree / 'out' / 'model' / 'runs' / selected / 'selection.json')
                               .read_text()) for tree in runs]
        strip = lambda rows: [{k: v for k, v in r.items() if k != 'path'} for r in rows]  # noqa: E731
        assert strip(evidence[0]['candidates']) == strip(evidence[1]['candidates'])
        assert evidence[0]['chosen']['label'] == evidence[1]['chosen']['label']
        assert evidence[0]['chosen']['chunk_frames'] == evidence[1]['chosen']['chunk_frames']
