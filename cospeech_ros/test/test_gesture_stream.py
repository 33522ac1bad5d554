"""Streaming generation: windows, seams, noise, and the offline limit."""

from __future__ import annotations

import numpy as np
import pytest
from untrained import UntrainedGenerator

from cospeech_ros.features.prosody import ENERGY, PITCH
from cospeech_ros.model.bundle import build_meta, load_bundle, save_bundle
from cospeech_ros.model.generate import generate_poses
from cospeech_ros.model.scaler import MinMaxScaler
from cospeech_ros.streaming.gesture_stream import GestureStreamer, StreamSettings


@pytest.fixture(scope='module')
def bundle(tmp_path_factory):
    G = UntrainedGenerator(seed=0)
    path = tmp_path_factory.mktemp('b') / 'm.safetensors'
    save_bundle(path, G, MinMaxScaler(np.zeros(6), np.ones(6)),
                MinMaxScaler(np.full(33, -40.0), np.full(33, 140.0)),
                build_meta('cgan', G, {}, {}))
    return load_bundle(path)


def features(frames: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 20
    f = np.column_stack([np.sin(2 * np.pi * 0.7 * t + k) for k in range(6)]) * 0.4 + 0.5
    return f + rng.normal(0, 0.02, f.shape)


def run(bundle, feats, settings):
    streamer = GestureStreamer(bundle, settings)
    out = []
    for f in feats:
        out += streamer.push(f)
    out += streamer.flush()
    assert [k for k, _ in out] == list(range(len(feats)))     # every frame once, in order
    return np.array([p for _, p in out])


@pytest.mark.parametrize(('pause_frames', 'gate_db'), [(None, None), (5, None), (None, 6.0)])
def test_long_windows_reproduce_offline_generation(bundle, pause_frames, gate_db):
    feats = features(120)
    pauses = [*range(30, 37), *range(70, 78)]
    feats[pauses, PITCH] = 0.0                              # two pauses: three phrases
    feats[pauses, ENERGY] = 0.1                             # at a noise floor of 22 dB
    settings = StreamSettings(context_frames=500, lookahead_frames=500, hop_frames=1,
                              blend_frames=0, chunk_frames=40, pause_frames=pause_frames, seed=3,
                              silence_gate_db=gate_db)
    streamed = run(bundle, feats, settings)
    offline = generate_poses(bundle, feats, seed=3, chunk_frames=40, pause_frames=pause_frames,
                             silence_gate_db=gate_db)
    np.testing.assert_allclose(streamed, offline, atol=1e-4)
    plain = generate_poses(bundle, feats, seed=3, chunk_frames=40, pause_frames=None)
    if pause_frames:     # the phrases' noise differs from fixed chunks', so does the motion
        assert np.abs(plain[37:] - offline[37:]).max() > 0.1
    if gate_db:          # the pauses read as silence, so the motion changes
        assert np.abs(plain - offline).max() > 0.1


@pytest.mark.parametrize(('lookahead', 'hop', 'blend'), [(6, 2, 4), (4, 1, 2), (10, 4, 6), (2, 2, 0)])
def test_seams_respect_the_stated_speed_bound(bundle, lookahead, hop, blend):
    """The module's bound, factor 1, on each window's raw predictions N and the previous
    window's estimates P: at a seam |out_k - out_k-1| <= |P_k - out_k-1| + |N_k - P_k| / (B+1);
    inside a window |out_k - out_k-1| <= max(|dN|, |dP|) + |N_k-1 - P_k-1| / (B+1)."""
    feats = features(200, seed=1)
    settings = StreamSettings(context_frames=30, lookahead_frames=lookahead, hop_frames=hop,
                              blend_frames=blend, seed=0)
    streamer = GestureStreamer(bundle, settings)
    windows = []                          # (first emitted frame, P, N by absolute frame)
    generate = bundle.generate

    def recording(feats_window, noise):
        poses = generate(feats_window, noise)
        start = streamer.frames_received - len(feats_window)
        windows.append((streamer.frames_emitted, dict(streamer._previous),
                        {start + i: pose for i, pose in enumerate(poses)}))
        return poses

    emitted = []
    try:
        bundle.generate = recording
        for f in feats:
            emitted += streamer.push(f)
        emitted += streamer.flush()
    finally:
        bundle.generate = generate
    out = dict(emitted)
    assert sorted(out) == list(range(200))
    norm = np.linalg.norm
    checked = 0
    stops = [w[0] for w in windows[1:]] + [len(out)]      # a window emits up to the next one's first
    for (first, previous, raw), stop in zip(windows, stops):
        for k in range(max(first, 1), stop):
            step = norm(out[k] - out[k - 1])
            if k == first:
                bound = norm(previous[k] - out[k - 1]) + norm(raw[k] - previous[k]) / (blend + 1)
            elif k in previous and k - 1 in previous:
                bound = max(norm(raw[k] - raw[k - 1]), norm(previous[k] - previous[k - 1])) + \
                    norm(raw[k - 1] - previous[k - 1]) / (blend + 1)
            else:
                bound = norm(raw[k] - raw[k - 1])
            assert step <= bound + 1e-5, (k, first, step, bound)
            checked += 1
    assert checked >= 150


def test_streaming_settings_are_validated():
    with pytest.raises(ValueError):
        StreamSettings(hop_frames=0)
    with pytest.raises(ValueError):
        StreamSettings(lookahead_frames=2, blend_frames=3)
    assert StreamSettings(lookahead_frames=6, hop_frames=2).latency_frames == 7


def test_bad_frames_are_refused(bundle):
    streamer = GestureStreamer(bundle)
    with pytest.raises(ValueError, match='6 finite features'):
        streamer.push(np.zeros(5))
    with pytest.raises(ValueError, match='finite'):
        streamer.push(np.full(6, np.nan))
    assert streamer.frames_received == 0
