"""Prosodic features: parity with the authors' code, input formats, streaming agreement."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io.wavfile
from inputs import espeak, shared_path

from cospeech_ros.features.audio import (
    Audio,
    AudioFormatError,
    decode_pcm,
    encode_pcm,
    read_wav,
)
from cospeech_ros.features.compare import agreement, column_errors
from cospeech_ros.features.prosody import FEATURE_COUNT, ProsodyError, ProsodyFrames, extract_prosody
from cospeech_ros.features.streaming import StreamingProsodyExtractor

REFERENCES = ('en_gb_f', 'en_us_m', 'ja')


@pytest.mark.parametrize('name', REFERENCES)
def test_offline_features_match_the_authors_code(name):
    wav = shared_path('reference', 'prosody', f'{name}.wav')
    expected = np.load(wav.with_suffix('.ref.npz'))['features']
    frames = extract_prosody(read_wav(wav))
    assert frames.features.shape == expected.shape
    np.testing.assert_allclose(frames.features, expected, rtol=0, atol=1e-4)


def test_raw_prosody_is_consistent_with_the_features(speech_wav):
    frames = extract_prosody(read_wav(speech_wav))
    assert len(frames) > 40
    assert frames.voiced.mean() > 0.3
    assert np.all(frames.f0[~frames.voiced] >= 0)
    voiced_f0 = frames.f0[frames.voiced]
    assert np.all((voiced_f0 > 60) & (voiced_f0 < 650))
    # pitch feature is the mean of max(log(f0+1)-4, 0) over samples: positive where voiced
    assert np.all(frames.features[frames.voiced, 3] > 0)
    assert np.all(frames.intensity > 0)


def _write(path, data, rate):
    scipy.io.wavfile.write(path, rate, data)
    return path


def test_sample_formats_and_channels_agree(tmp_path, speech_wav):
    rate, pcm16 = scipy.io.wavfile.read(speech_wav)
    ref = extract_prosody(read_wav(speech_wav)).features
    as_float = pcm16.astype(np.float32) / 32768
    variants = {
        'int32': (pcm16.astype(np.int32) << 16),
        'float32': as_float,
        'stereo': np.column_stack([pcm16, pcm16]),
        'stereo-float': np.column_stack([as_float, as_float]),
    }
    for name, data in variants.items():
        frames = extract_prosody(read_wav(_write(tmp_path / f'{name}.wav', data, rate)))
        np.testing.assert_allclose(frames.features, ref, atol=1e-6, err_msg=name)


def test_any_sample_rate(tmp_path):
    for rate in (8000, 16000, 48000):
        wav = espeak(tmp_path / 'a.wav', 'Testing one two three.')
        audio = read_wav(wav)
        resampled = Audio(np.interp(np.arange(int(audio.duration * rate)) / rate,
                                    np.arange(len(audio.samples)) / audio.sample_rate,
                                    audio.samples), rate)
        frames = extract_prosody(resampled)
        assert abs(len(frames) - audio.duration * 20) <= 1
        assert frames.voiced.mean() > 0.2, rate


def test_short_silent_and_clipped_input():
    rate = 16000
    # fewer than ten 5 ms samples -> no frame, no crash
    for n in (0, 1, 10, int(0.05 * rate)):
        assert len(extract_prosody(Audio(np.zeros(n), rate))) == 0
    # just long enough for one frame but shorter than Praat's windows: undefined -> zeros
    one = extract_prosody(Audio(np.zeros(int(0.06 * rate)), rate))
    assert len(one) == 1 and np.all(one.features == 0)
    silence = extract_prosody(Audio(np.zeros(rate * 2), rate))
    assert len(silence) == 39 and not silence.voiced.any()
    assert np.all(np.isfinite(silence.features))
    t = np.arange(rate * 2) / rate
    clipped = np.clip(5 * np.sin(2 * np.pi * 150 * t), -1, 1)
    frames = extract_prosody(Audio(clipped, rate))
    assert np.all(np.isfinite(frames.features)) and frames.voiced.mean() > 0.8
    assert abs(np.median(frames.f0[frames.voiced]) - 150) < 3


def test_a_praat_failure_is_an_error_not_silence():
    # 2 s at 100 Hz: long enough for every window, but Praat cannot analyse its pitch; the
    # features must not silently become zeros (which read as silence)
    with pytest.raises(ProsodyError, match='Praat could not compute the pitch'):
        extract_prosody(Audio(np.random.default_rng(0).normal(0, 0.1, 200), 100))
    extractor = StreamingProsodyExtractor(100)
    with pytest.raises(ProsodyError):
        extractor.push(np.random.default_rng(0).normal(0, 0.1, 200))
        extractor.flush()


def test_bad_audio_is_refused_clearly(tmp_path):
    with pytest.raises(AudioFormatError, match='no such file'):
        read_wav(tmp_path / 'missing.wav')
    (tmp_path / 'bad.wav').write_bytes(b'RIFF....not a wave')
    with pytest.raises(AudioFormatError, match='not a readable WAV'):
        read_wav(tmp_path / 'bad.wav')
    with pytest.raises(AudioFormatError, match='unknown PCM encoding'):
        decode_pcm(b'\0\0', 'MP3', 1)
    with pytest.raises(AudioFormatError, match='whole number'):
        decode_pcm(b'\0\0\0', 'S16LE', 1)
    with pytest.raises(AudioFormatError, match='NaN'):
        decode_pcm(np.array([np.nan], '<f4').tobytes(), 'F32LE', 1)


@pytest.mark.parametrize('encoding', ['S16LE', 'S32LE', 'F32LE'])
def test_pcm_round_trip(encoding):
    samples = np.sin(np.linspace(0, 20, 999)) * 0.9
    decoded = decode_pcm(encode_pcm(samples, encoding), encoding, 1)
    np.testing.assert_allclose(decoded, samples, atol=1 / 32768 if encoding == 'S16LE' else 1e-7)
    stereo = np.repeat(np.frombuffer(encode_pcm(samples, encoding), dtype=np.uint8).reshape(
        len(samples), -1), 2, axis=0).reshape(-1)
    assert len(decode_pcm(stereo.tobytes(), encoding, 2)) == len(samples)


def _stream(audio: Audio, chunk: int, **kwargs) -> ProsodyFrames:
    return StreamingProsodyExtractor(audio.sample_rate, **kwargs).stream(audio.samples, chunk)


def _streaming_cases():
    cases = [('espeak', None)]
    cases += [(name, ('reference', 'prosody', f'{name}.wav')) for name in REFERENCES]
    cases.append(('beat', ('data', 'beat_2_scott_0_1_1', '2_scott_0_1_1.wav')))
    return cases


@pytest.mark.parametrize(('name', 'parts'), _streaming_cases(), ids=lambda v: v if isinstance(v, str) else '')
def test_streaming_agrees_with_offline(name, parts, speech_wav):
    # Tolerances: Praat's frame grid is centred in whatever sound it analyses, so the streamer
    # samples pitch and intensity on a grid offset by up to half a 5 ms step from the offline
    # one, and the pitch path (Viterbi) sees only `context` + `lookahead` of audio. Voicing
    # flips at the edges of voiced stretches and the odd octave decision are the expected
    # differences; they stay under 2 % of frames on every recording we have. Intensity is a
    # local analysis: only the grid offset remains, which shows at abrupt onsets (espeak's
    # silences): mean error of hundredths of a dB, 95th percentile under 1 dB.
    audio = read_wav(shared_path(*parts) if parts else speech_wav)
    offline = extract_prosody(audio)
    stream = _stream(audio, chunk=int(0.02 * audio.sample_rate))
    assert len(stream) == len(offline)
    a = agreement(stream, offline)
    assert a['voicing'] >= 0.98, a
    assert a['f0_within_1st'] >= 0.98, a
    assert a['intensity_mae_db'] <= 0.5, a
    assert a['intensity_p95_db'] <= 1.5, a
    assert a['energy_mae'] <= 0.01, a
    np.testing.assert_allclose(stream.features.mean(0), offline.features.mean(0), atol=0.02)


# Frame-by-frame tolerances for the six model inputs, as mean |stream - offline| over the
# column's standard deviation on the recording (and a correlation floor where it is
# meaningful). Measured worst cases on these five recordings (test ids in brackets): energy
# 0.008 [espeak, ja], d_energy 0.029 [ja], pitch 0.066 [en_us_m], d_pitch 0.088 [espeak],
# dd_energy 0.25 [espeak], dd_pitch 0.39 [en_us_m]. Each 5 ms voicing decision that differs at
# the edge of a voiced stretch (the Viterbi path sees only context + lookahead) moves pitch by
# a whole step, d_pitch by that step / 5 ms and dd_pitch by twice that, so the second
# derivatives are where streaming departs most from offline; the Praat grid offset does the
# same to intensity at abrupt onsets. The model's output under these differences is measured
# by bench/bench_lookahead_quality.py (streaming vs offline KDE).
COLUMN_TOLERANCE = {'energy': (0.02, 0.999), 'd_energy': (0.05, 0.98), 'dd_energy': (0.35, 0.8),
                    'pitch': (0.1, 0.92), 'd_pitch': (0.12, 0.9), 'dd_pitch': (0.5, None)}


@pytest.mark.parametrize(('name', 'parts'), _streaming_cases(), ids=lambda v: v if isinstance(v, str) else '')
def test_streaming_matches_offline_on_every_model_input(name, parts, speech_wav):
    audio = read_wav(shared_path(*parts) if parts else speech_wav)
    errors = column_errors(_stream(audio, chunk=int(0.02 * audio.sample_rate)), extract_prosody(audio))
    for column, (mae_rel, corr) in COLUMN_TOLERANCE.items():
        assert errors[column]['mae_rel'] <= mae_rel, (column, errors[column])
        if corr is not None:
            assert errors[column]['corr'] >= corr, (column, errors[column])


def test_streaming_frames_do_not_depend_on_chunk_size(speech_wav):
    audio = read_wav(speech_wav)
    rate = audio.sample_rate
    reference = _stream(audio, chunk=int(0.1 * rate))
    for chunk_s in (0.001, 0.0137, 0.5, 2.0):
        frames = _stream(audio, chunk=max(1, int(chunk_s * rate)))
        np.testing.assert_array_equal(frames.features, reference.features)
        np.testing.assert_array_equal(frames.f0, reference.f0)


def test_streaming_emits_frames_within_the_stated_lookahead(speech_wav):
    audio = read_wav(speech_wav)
    extractor = StreamingProsodyExtractor(audio.sample_rate)
    step = int(0.01 * audio.sample_rate)
    for i in range(0, len(audio.samples) - step, step):
        extractor.push(audio.samples[i:i + step])
        received = extractor.received_seconds
        # every frame whose end is more than max_latency ago has been emitted ...
        assert extractor.frames_emitted >= int((received - extractor.max_latency) / 0.05 + 1e-9)
        # ... and none that still lacks its lookahead
        if extractor.frames_emitted:
            assert extractor.frames_emitted * 0.05 + extractor.lookahead <= received + 1e-6


def test_streaming_memory_is_bounded():
    rate = 16000
    extractor = StreamingProsodyExtractor(rate)
    rng = np.random.default_rng(0)
    emitted = 0
    for _ in range(600):            # 10 minutes of 1 s chunks
        emitted += len(extractor.push(rng.normal(0, 0.05, rate)))
        assert extractor._buffer.nbytes <= 8 * rate * (extractor.context + 1.2)
    assert emitted >= 600 * 20 - 4


def test_streaming_rejects_bad_settings():
    # (context 0 would put each window's peak sample inside its first frames' analysis windows)
    for kwargs in ({'lookahead': 0.0}, {'context': -1}, {'context': 0.0}, {'context': 0.03},
                   {'hop_frames': 0}):
        with pytest.raises(ValueError):
            StreamingProsodyExtractor(16000, **kwargs)
    StreamingProsodyExtractor(16000, context=0.04)
    assert FEATURE_COUNT == 6
