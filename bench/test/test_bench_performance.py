"""The performance benchmarks run on tiny inputs and write well-formed results (no timing asserts).

One fixture runs each benchmark once into a folder, as `make bench` does; the report is then
built from that folder.
"""

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

import bench_footprint
import bench_latency
import bench_lookahead_quality
import bench_offline
import bench_speech_sync
import bench_under_load
import report


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp('bench')
    bench_offline.main(['--seconds', '2', '5', '--repeats', '1', '--json', str(out / 'offline.json')])
    bench_lookahead_quality.main(['--utterances', '2', '--lookahead-frames', '0', '38',
                                  '--json', str(out / 'lookahead_quality.json'),
                                  '--plot', str(out / 'quality.png')])
    bench_latency.main(['--minutes', '0.2', '--lookahead-frames', '6',
                        '--json', str(out / 'latency.json')])
    bench_footprint.main(['--repeats', '1', '--calls', '2', '--warmup', '1',
                          '--json', str(out / 'footprint.json')])
    bench_speech_sync.main(['--sentences', '2', '--json', str(out / 'speech_sync.json')])
    bench_under_load.main(['--loads', '0', '--sentences', '2', '--live-seconds', '8',
                           '--json', str(out / 'under_load.json')])
    return out


def read(folder: Path, name: str):
    return json.loads((folder / f'{name}.json').read_text())


def test_offline_reports_every_stage_for_each_length(results):
    rows = read(results, 'offline')
    assert [r['audio_s'] for r in rows] == [2.0, 5.0]
    for r in rows:
        assert r['frames'] == round(r['audio_s'] * 20) - 1 or r['frames'] == round(r['audio_s'] * 20)
        assert r['threads'] == 1
        assert set(r['rtf']) == {'features', 'generation', 'retargeting', 'total'}
        assert all(v > 0 for v in r['seconds'].values())


def test_quality_streaming_converges_to_offline_with_lookahead(results):
    q = read(results, 'lookahead_quality')
    assert (results / 'quality.png').stat().st_size > 10_000
    short, long = q['rows']
    assert (short['lookahead_s'], long['lookahead_s']) == (0.1, 2.0)
    # with 2 s of lookahead (most of these takes) the window sees almost what offline sees
    assert long['error_cm_all_joints'] < short['error_cm_all_joints']
    assert q['takes'] == 2 and q['frames'] > 0


def test_latency_accounts_for_every_hop_and_is_causal(results):
    [r] = read(results, 'latency')
    assert r['is_default'] and r['lookahead_s'] == 0.4
    assert r['nodes_alive_at_end'] == {'prosody_node': True, 'gesture_node': True}
    assert r['prosody_stream_restarts'] == 0 and r['trajectories_invalid'] == 0
    assert r['trajectories'] >= r['hops_expected'] > 0, bench_latency.stall_report(r)
    # a trajectory cannot be published before the audio it depends on was delivered: if the
    # hop-to-trajectory bookkeeping were off by a hop, the overhead would go negative
    assert r['overhead']['p50_ms'] > 0, bench_latency.stall_report(r)
    assert r['latency']['p50_ms'] > r['algorithmic_latency']['p50_ms'] >= 1e3 * r['lookahead_s']
    assert set(r['cpu_percent_of_one_core']) == {'prosody_node', 'gesture_node'}
    # the per-hop record: one row per measured hop, each published after its audio arrived,
    # and every Prosody frame of the one stream, in order, after its audio arrived
    assert r['hops_lost'] == 0 and len(r['hops']) == r['hops_expected']
    assert all(published > algorithmic for published, algorithmic in r['hops'])
    assert [seq for seq, _, _ in r['prosody_frames']] == list(range(len(r['prosody_frames'])))
    assert all(arrived > delivered for _, arrived, delivered in r['prosody_frames'])
    assert r['load_processes'] == 0


def test_footprint_times_start_up_and_the_service(results):
    f = read(results, 'footprint')
    s = f['startup_s']
    assert 0 < s['audio_subscribed_s'] < s['first_prosody_s'] < s['first_trajectory_s']
    assert set(f['import_s']) == {'prosody_node', 'gesture_node'}
    assert f['generate_gesture_10s']['calls'] == 2 and f['generate_gesture_10s']['frames'] == 199


def test_speech_sync_times_every_word_and_each_barge_in(results):
    s = read(results, 'speech_sync')
    assert s['sentences'] == 2 and s['offsets']['words'] >= 20
    assert len(s['barge_ins']) == 1
    assert s['barge_ins'][0]['sound_ms'] is not None and s['barge_ins'][0]['motion_ms'] is not None


def test_under_load_measures_both_paths_and_audits_every_trajectory(results):
    r = read(results, 'under_load')
    (row,) = r['loads']
    assert row['per_core'] == 0 and r['sentences'] == 3
    speech, live = row['speech'], row['live']
    assert speech['failed'] == 0 and speech['words']['words'] >= 20 and len(speech['drift_ms']) == 3
    assert speech['first_sound_ms']['long_seconds'] > 10
    assert live['frames'] > 100 and set(live['motion_latency_ms']) == {'p50', 'p99'}
    for path in (speech, live):
        assert set(path['cpu_percent']) >= {'prosody_node', 'gesture_node', 'sim_arm_node'}
        audit = path['pipeline']
        assert audit['trajectories_seen'] > 5 and audit['controller']['accepted'] > 5
        # behaviour, not timing: nothing beyond the limits, expired or refused on an idle machine
        # (the watcher judges expiry by when the middleware took each message, so its own
        # executor's lag in a busy test run does not count)
        assert audit['limit_violations'] == 0 and audit['expired_trajectories'] == 0
        assert audit['controller']['rejected'] == 0 and audit['controller']['limit_violations'] == 0


def test_report_has_a_section_per_result(results, tmp_path):
    notes = tmp_path / 'notes.md'
    notes.write_text('## What the numbers say\n\nanalysis')
    text = report.main([str(results), '-o', str(tmp_path / 'performance.md'), '--notes', str(notes),
                        '--figure', 'quality.png'])
    for heading in ('End-to-end streaming latency', 'Quality against lookahead',
                    'Real-time factor', 'Footprint', 'Speech and gestures in sync', 'Under load',
                    'What the numbers say'):
        assert f'## {heading}' in text
    assert 'nan' not in text.lower().replace('nanosec', '')
