"""docs/performance.md from the JSON files `make bench` writes (bench/*.py --json).

    scripts/env.sh python bench/report.py out/bench -o docs/performance.md --notes docs/performance-notes.md
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path


def machine() -> str:
    import torch

    lines = Path('/proc/cpuinfo').read_text().splitlines()
    cpu = next((line.split(':', 1)[1].strip() for line in lines if line.startswith('model name')),
               platform.processor() or 'unknown CPU')
    return (f'{cpu}, {os.cpu_count()} logical cores, Python {platform.python_version()}, '
            f'torch {torch.__version__}')


def load(folder: Path, name: str):
    path = folder / f'{name}.json'
    return json.loads(path.read_text()) if path.is_file() else None


def latency_section(rows: list[dict]) -> list[str]:
    out = ['## End-to-end streaming latency', '',
           f'`bench/bench_latency.py`: {rows[0]["audio_minutes"]} min of speech per setting at real time, '
           f'{rows[0]["chunk_samples"]}-sample chunks (32 ms at 16 kHz) stamped with their capture time, '
           'both nodes as processes with the shipped YAML except the gesture lookahead. Latency: a '
           "chunk's stamp -> publication of the first trajectory whose final points include the frame "
           "holding the chunk's first sample. *Algorithmic*: when the last audio sample that trajectory "
           "depends on was delivered (the frame's end, prosody lookahead 0.1 s and hop, gesture "
           'lookahead and hop, the chunk carrying it): the floor at these settings on any computer. '
           '*Overhead*: the rest (analysis, generation, retargeting, transport).', '',
           'Rows with other hops set both nodes\' `hop_frames` (`--hop-frames`); rows with CPU load ran '
           'that many CPU-bound processes beside the nodes (`--load`).', '',
           '| lookahead s | hop frames | CPU load | latency p50 / p95 / p99 ms | algorithmic p50 / p99 ms '
           '| overhead p50 / p95 / p99 ms | Prosody overhead p99 ms | CPU % of a core: prosody / gesture '
           '| trajectories (invalid) | hops lost |',
           '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for r in rows:
        lat, alg, over = r['latency'], r['algorithmic_latency'], r['overhead']
        cpu = r['cpu_percent_of_one_core']
        default = ' (default)' if r.get('is_default') else ''
        hops = r['settings']
        out.append(f'| {r["lookahead_s"]:g}{default} | {hops["prosody_hop"]} / {hops["gesture_hop"]} | '
                   f'{r.get("load_processes", 0)} | {lat["p50_ms"]} / {lat["p95_ms"]} / '
                   f'{lat["p99_ms"]} | {alg["p50_ms"]} / {alg["p99_ms"]} | {over["p50_ms"]} / '
                   f'{over["p95_ms"]} / {over["p99_ms"]} | {r.get("prosody_overhead", {}).get("p99_ms")} | '
                   f'{cpu["prosody_node"]} / {cpu["gesture_node"]} | '
                   f'{r["trajectories"]} ({r["trajectories_invalid"]}) | {r.get("hops_lost")} |')
    return [*out, '']


def model_name(result: dict) -> str:
    """The bundle's description (results from before it was recorded: its kind)."""
    return result.get('model_description', f'the {result["model_kind"]} model')


def quality_section(q: dict, figure: str | None) -> list[str]:
    out = ['## Quality against lookahead', '',
           f'`bench/bench_lookahead_quality.py`: {q["takes"]} takes ({q["frames"]} frames) of a '
           f'{q["corpus"]} corpus, model: {model_name(q)}; streaming (the nodes\' code: 512-sample '
           'chunks, prosody lookahead 0.1 s, gesture lookahead varied) vs offline with the same noise. '
           f'Offline KDE log-likelihood of the real motion: {q["offline_kde_log_likelihood"]} ± '
           f'{q["offline_kde_standard_error"]}.', '',
           '| lookahead s | position error vs offline, cm: all joints / hands / p95 | KDE log-likelihood '
           '| vs offline |', '| --- | --- | --- | --- |']
    for r in q['rows']:
        out.append(f'| {r["lookahead_s"]:g} | {r["error_cm_all_joints"]:.2f} / {r["error_cm_hands"]:.2f} / '
                   f'{r["error_cm_p95"]:.2f} | {r["kde_log_likelihood"]:.1f} | '
                   f'{100 * r["kde_relative_to_offline"]:+.1f} % |')
    out += ['', f'Smallest lookahead within 10 % of the offline log-likelihood: '
                f'**{q["recommended_lookahead_s"]} s**.', '']
    if figure:
        out += [f'![quality against lookahead]({figure})', '']
    return out


def offline_section(rows: list[dict]) -> list[str]:
    out = ['## Real-time factor of the offline pipeline', '',
           f'`bench/bench_offline.py`: one thread, model: {model_name(rows[0])}; robot {rows[0]["robot"]}, '
           'best of 3. Generation runs the NumPy forward pass the nodes use; the torch column is the '
           'same weights through the training model, for comparison (not part of the total).', '',
           '| audio s | features ms | generation ms | retargeting ms | total ms | RTF '
           '| torch generation ms |',
           '| --- | --- | --- | --- | --- | --- | --- |']
    for r in rows:
        s = r['seconds']
        out.append(f'| {r["audio_s"]:g} | {1e3 * s["features"]:.1f} | {1e3 * s["generation"]:.1f} | '
                   f'{1e3 * s["retargeting"]:.1f} | {1e3 * s["total"]:.1f} | {r["rtf"]["total"]:.4f} | '
                   f'{1e3 * s["generation_torch"]:.1f} |')
    return [*out, '']


def footprint_section(f: dict, latency: list[dict] | None) -> list[str]:
    s, g = f['startup_s'], f['generate_gesture_10s'] or {}
    out = ['## Footprint', '', '`bench/bench_footprint.py` (median of its cold starts) and, for CPU, '
           '`bench/bench_latency.py` at the default lookahead.', '',
           '| | prosody_node | gesture_node |', '| --- | --- | --- |',
           f'| import time of the node module, s | {f["import_s"]["prosody_node"]} | '
           f'{f["import_s"]["gesture_node"]} |',
           f'| resident memory after start-up, MiB | {f["rss_mb_after_startup"].get("prosody_node")} | '
           f'{f["rss_mb_after_startup"].get("gesture_node")} |']
    default = next((r for r in latency or [] if r.get('is_default')), None)
    if default:
        cpu, rss = default['cpu_percent_of_one_core'], default['rss_mb_end']
        out += [f'| CPU % of one core at real time | {cpu["prosody_node"]} | {cpu["gesture_node"]} |',
                f'| resident memory after {default["audio_minutes"]} min of speech, MiB | '
                f'{rss["prosody_node"]} | {rss["gesture_node"]} |']
    out += ['', f'Start-up, from starting both processes while the microphone already streams: audio '
                f'subscription matched after {s.get("audio_subscribed_s")} s, first Prosody frame '
                f'{s.get("first_prosody_s")} s, **first trajectory {s.get("first_trajectory_s")} s**.', '']
    if g:
        out += [f'GenerateGesture, 10 s utterance ({g["frames"]} frames), {g["calls"]} calls after warm-up: '
                f'**median {g["median_ms"]} ms**, p95 {g["p95_ms"]} ms (client round trip).', '']
    return out


def training_section(t: dict) -> list[str]:
    sec, gf = t['seconds_per_iteration'], t['gflops']
    out = ['## Training throughput', '',
           f'`bench/bench_training.py`: Algorithm 2 with Table 1 settings (batch {t["batch"]}, '
           f'{t["unroll_steps"]} unrolling steps, sequences of ~{t["mean_frames"]} frames), {t["device"]}, '
           f'{t["threads"]} threads; {t["tflop_per_iteration"]:.2f} TFLOP per iteration (analytic '
           'count).', '',
           '| mode | s / iteration | speed-up | GFLOP/s |', '| --- | --- | --- | --- |']
    for k, v in sec.items():
        out.append(f'| {k.replace("_", " ")} | {v:.2f} | {t["speedup"][k]:.2f}x | {gf[k]:.0f} |')
    if 'gemm_peak_gflops' in t:
        peak = t['gemm_peak_gflops']
        out += ['', f'GEMM peak of this CPU (2048² matmul): fp32 {peak["fp32"]:.0f} GFLOP/s, '
                    f'bf16 {peak["bf16"]:.0f} GFLOP/s.']
    return [*out, '']


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('results', help='folder of the JSON files')
    p.add_argument('-o', '--output', required=True)
    p.add_argument('--notes', help='Markdown appended after the tables (analysis)')
    p.add_argument('--figure', help='the quality plot, relative to the output file')
    p.add_argument('--command', default='make bench')
    args = p.parse_args(argv)
    folder = Path(args.results)
    meta = load(folder, 'meta') or {}
    lines = ['# Performance', '',
             f'Generated by `{args.command}` on {machine()}'
             + (f', {meta["date"]}, in {meta["seconds"]} s' if meta else '') + '. '
             'Every figure below is printed by the script named in its section.', '']
    import bench_speech_sync
    import bench_under_load

    sections = {'latency': latency_section,
                'lookahead_quality': lambda r: quality_section(r, args.figure),
                'offline': offline_section,
                'footprint': lambda r: footprint_section(r, results['latency']),
                'training': training_section,
                'speech_sync': bench_speech_sync.section,
                'under_load': bench_under_load.section}
    results = {name: load(folder, name) for name in sections}
    if results['latency']:      # the extra rows of make bench: both hops at 1, one CPU hog
        results['latency'] += [row for extra in ('latency_hop1', 'latency_load')
                               for row in load(folder, extra) or []]
    for name, section in sections.items():
        if results[name]:
            lines += section(results[name])
    if args.notes:
        lines += [Path(args.notes).read_text().strip(), '']
    text = '\n'.join(lines)
    Path(args.output).write_text(text)
    print(f'{args.output}: {len(lines)} lines')
    return text


if __name__ == '__main__':
    main()
