"""``collab-uav report BAG_OR_DIR``: the paper's figures of merit, computed from a bag alone.

Writes, next to the bag (or into ``--out``): ``metrics.json`` (see :func:`compute_metrics` for its
shape), ``report.md`` (each number beside the paper's), and PNG plots in the style of the paper's
Figs. 6–8 (position and relative position against time: reference, estimate, truth).

Ground truth (``/sim/...``) is used when the bag has it, the estimates otherwise (the on-board
``/rear/relative_pose`` or, in motion-capture runs, ``/mocap/*``). The scenario (and so which of the
paper's tables a run reproduces) comes from the bag's ``/sim/scenario`` topic.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from collab_uav_tools.bag_reader import pose_series, read_bag, resolve_bag_path
from collab_uav_tools.metrics import (
    first_change_time,
    front_axis_metrics,
    piecewise_reference,
    relative_axis_metrics,
)

AXES = ('x', 'y', 'z')

# The paper's numbers. Relative position (Tables 5–7): settling time [s] (5 cm), max error [m],
# RMS error [m]. Front UAV (section text): settling time [s] (5 %), max overshoot [m].
PAPER_RELATIVE = {
    5: {'x': (11.0, 0.422, 0.2329), 'y': (6.0, 0.22, 0.1045), 'z': (8.0, 0.43, 0.2025)},
    6: {'x': (5.0, 0.27, 0.1419), 'y': (8.0, 0.22, 0.1170), 'z': (10.0, 0.388, 0.1939)},
    7: {'x': (10.6, 0.888, 0.3478), 'y': (9.0, 0.226, 0.1254)},
}
PAPER_FRONT = {
    5: {'x': (5.4, 0.038), 'y': (5.6, 0.036), 'z': (8.9, 0.0)},
    6: {'x': (8.0, 0.0), 'y': (10.5, 0.041), 'z': (10.0, 0.007)},
    7: {'x': (10.6, None), 'y': (10.2, None)},
}
SECTION_OF_TABLE = {5: '7.2 (step analysis)', 6: '7.3 (intermediary filters)',
                    7: '7.4 (position and orientation filters)'}


class ReportError(RuntimeError):
    """The bag lacks what a report needs (no reference, no position)."""


def _round(value: Any) -> Any:
    if isinstance(value, float):
        return None if not math.isfinite(value) else round(value, 6)
    if isinstance(value, dict):
        return {k: _round(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_round(v) for v in value]
    return value


def _scenario_info(bag) -> dict[str, Any]:
    msgs = bag.get('/sim/scenario') or []
    if not msgs:
        return {}
    try:
        return json.loads(msgs[-1][1].data)
    except (ValueError, AttributeError):
        return {}


def _references(bag, topic: str, n: int, default: np.ndarray | None):
    msgs = bag.get(topic) or []
    if not msgs:
        return np.zeros(0), np.zeros((0, n))
    t, xyz, q = pose_series(bag, topic, stamp='header')
    if n == 4:
        yaw = np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]),
                         1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
        return t, np.column_stack([xyz, yaw])
    return t, xyz


def _relative_from_mocap(bag):
    tf, pf, _ = pose_series(bag, '/mocap/front/pose', stamp='header')
    tr, pr, qr = pose_series(bag, '/mocap/rear/pose', stamp='header')
    common, i_f, i_r = np.intersect1d(np.round(tf, 6), np.round(tr, 6), return_indices=True)
    yaw = np.arctan2(2 * (qr[i_r, 3] * qr[i_r, 2] + qr[i_r, 0] * qr[i_r, 1]),
                     1 - 2 * (qr[i_r, 1] ** 2 + qr[i_r, 2] ** 2))
    d = pf[i_f] - pr[i_r]
    c, s = np.cos(yaw), np.sin(yaw)
    rel = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
    return tf[i_f], rel


def load_series(bag) -> dict[str, Any]:
    """Every time series a report needs, from a bag read with :func:`read_bag`."""
    info = _scenario_info(bag)
    series: dict[str, Any] = {'scenario': info}
    t_ref, ref = _references(bag, '/front/reference', 4, None)
    if t_ref.size == 0:
        raise ReportError('the bag has no /front/reference: nothing to measure against')
    series['front_reference'] = (t_ref, ref)
    default_rel = np.array(info.get('relative_reference_m', [3.5, 0.0, 0.0]), dtype=float)
    t_rel_ref, rel_ref = _references(bag, '/rear/relative_reference', 3, default_rel)
    series['relative_reference'] = (t_rel_ref, rel_ref, default_rel)
    if bag.get('/sim/front/pose'):
        t, p, _ = pose_series(bag, '/sim/front/pose', stamp='header')
        series['front_truth'] = (t, p)
    for topic in ('/front/odom', '/mocap/front/pose'):
        if bag.get(topic):
            t, p, _ = pose_series(bag, topic, stamp='header')
            series['front_estimate'] = (t, p, topic)
            break
    if bag.get('/sim/relative_pose'):
        t, p, _ = pose_series(bag, '/sim/relative_pose', stamp='header')
        series['relative_truth'] = (t, p)
    if bag.get('/rear/relative_pose'):
        t, p, _ = pose_series(bag, '/rear/relative_pose', stamp='header')
        series['relative_estimate'] = (t, p, '/rear/relative_pose')
    elif bag.get('/mocap/front/pose') and bag.get('/mocap/rear/pose'):
        t, p = _relative_from_mocap(bag)
        series['relative_estimate'] = (t, p, 'motion capture')
    # The flight is the scenario's duration, up to the first sample at or past it (the period a
    # lockstep run ends on): what a bag holds later (the formation landing of an over-the-wire
    # mission) is not measured against the references.
    end = info.get('duration_s')
    if isinstance(end, (int, float)) and end > 0:
        for key in ('front_truth', 'front_estimate', 'relative_truth', 'relative_estimate'):
            if key in series:
                t, p, *rest = series[key]
                keep = t < end - 1e-9
                after = np.flatnonzero(~keep)
                if after.size:
                    keep[after[0]] = True
                series[key] = (t[keep], p[keep], *rest)
    if 'front_truth' not in series and 'front_estimate' not in series:
        raise ReportError('the bag has no front UAV position (/sim/front/pose, /front/odom or '
                          '/mocap/front/pose)')
    if 'relative_truth' not in series and 'relative_estimate' not in series:
        raise ReportError('the bag has no relative position (/sim/relative_pose, '
                          '/rear/relative_pose or both /mocap poses)')
    return series


def compute_metrics(series: dict[str, Any]) -> dict[str, Any]:
    """metrics.json: ``{"relative": {axis: {settling_time_s, max_error_m, rms_error_m}},
    "front": {axis: {settling_time_s, overshoot_m, step_m, max_deviation_m}}, ...}``."""
    t_ref, ref = series['front_reference']
    t0 = first_change_time(t_ref, ref[:, :3])
    front_src = 'truth' if 'front_truth' in series else 'estimate'
    t_f, p_f = series['front_truth'] if front_src == 'truth' else series['front_estimate'][:2]
    rel_src = 'truth' if 'relative_truth' in series else 'estimate'
    t_r, p_r = (series['relative_truth'] if rel_src == 'truth' else
                series['relative_estimate'][:2])
    start = t0 if t0 is not None else float(min(t_f[0], t_r[0]))
    ref_at_front = piecewise_reference(t_f, t_ref, ref[:, :3])
    t_rr, rel_ref, default_rel = series['relative_reference']
    rel_ref_at = piecewise_reference(t_r, t_rr, rel_ref, default_rel)
    metrics: dict[str, Any] = {
        'relative': {a: relative_axis_metrics(t_r, p_r[:, i], rel_ref_at[:, i], start)
                     for i, a in enumerate(AXES)},
        'front': {a: front_axis_metrics(t_f, p_f[:, i], ref_at_front[:, i], start)
                  for i, a in enumerate(AXES)},
        'sources': {'front': front_src, 'relative': rel_src},
        't0_s': start,
        'run_end_s': float(min(t_f[-1], t_r[-1])),
        'scenario': series['scenario'].get('name'),
        'paper_table': (series['scenario'].get('paper') or {}).get('table'),
    }
    # With truth in the bag, the same figures measured on the estimates as well: what the
    # controllers saw (the paper's on-board numbers may be either; section 7.4 does not say).
    if front_src == 'truth' and 'front_estimate' in series:
        t_e, p_e, src = series['front_estimate']
        ref_at_e = piecewise_reference(t_e, t_ref, ref[:, :3])
        metrics['front_estimate'] = {a: front_axis_metrics(t_e, p_e[:, i], ref_at_e[:, i], start)
                                     for i, a in enumerate(AXES)}
        metrics['sources']['front_estimate'] = src
    if rel_src == 'truth' and 'relative_estimate' in series:
        t_e, p_e, src = series['relative_estimate']
        rel_ref_e = piecewise_reference(t_e, t_rr, rel_ref, default_rel)
        metrics['relative_estimate'] = {
            a: relative_axis_metrics(t_e, p_e[:, i], rel_ref_e[:, i], start)
            for i, a in enumerate(AXES)}
        metrics['sources']['relative_estimate'] = src
    return _round(metrics)


def _fmt(value: Any, unit: str, scale: float = 1.0, digits: int = 1) -> str:
    if value is None:
        return '—'
    return f'{value * scale:.{digits}f} {unit}'


def markdown_report(metrics: dict[str, Any], bag_path: str) -> str:
    table = metrics.get('paper_table')
    lines = [f'# Report: {metrics.get("scenario") or "run"}', '',
             f'Bag: `{bag_path}`. Times from the first change of the front reference '
             f'(t0 = {metrics["t0_s"]:.3f} s) to the end of the run ({metrics["run_end_s"]:.2f} s). '
             f'Front position from {metrics["sources"]["front"]}, relative position from '
             f'{metrics["sources"]["relative"]}.', '']
    paper_rel = PAPER_RELATIVE.get(table, {})
    paper_front = PAPER_FRONT.get(table, {})
    if table:
        lines += [f'Paper: section {SECTION_OF_TABLE.get(table, "?")}, Table {table}.', '']
    lines += ['## Relative position (rear UAV)', '',
              '| axis | settling (5 cm) | paper | max error | paper | RMS error | paper |',
              '|---|---|---|---|---|---|---|']
    for a in AXES:
        m = metrics['relative'][a]
        p = paper_rel.get(a, (None, None, None))
        lines.append(f'| {a} | {_fmt(m["settling_time_s"], "s")} | {_fmt(p[0], "s")} | '
                     f'{_fmt(m["max_error_m"], "cm", 100)} | {_fmt(p[1], "cm", 100)} | '
                     f'{_fmt(m["rms_error_m"], "cm", 100, 2)} | {_fmt(p[2], "cm", 100, 2)} |')
    lines += ['', '## Front UAV', '',
              '| axis | step | settling (5 %) | paper | max overshoot | paper |',
              '|---|---|---|---|---|---|']
    for a in AXES:
        m = metrics['front'][a]
        p = paper_front.get(a, (None, None))
        lines.append(f'| {a} | {_fmt(m["step_m"], "m", 1, 2)} | {_fmt(m["settling_time_s"], "s")}'
                     f' | {_fmt(p[0], "s")} | {_fmt(m["overshoot_m"], "cm", 100)} | '
                     f'{_fmt(p[1], "cm", 100)} |')
    sources = metrics.get('sources', {})
    on_board = [k for k in ('front_estimate', 'relative_estimate') if k in metrics
                and sources.get(k) not in (None, 'motion capture', '/mocap/front/pose')]
    if on_board:
        lines += ['', '## The same, measured on the on-board estimates', '',
                  'What the controllers saw (' + ', '.join(f'{k.split("_")[0]}: '
                                                           f'`{sources[k]}`' for k in on_board)
                  + '); the truth above is what the vehicles did.', '',
                  '| axis | front settling (5 %) | front overshoot | relative settling (5 cm) | '
                  'relative max error | relative RMS error |', '|---|---|---|---|---|---|']
        for a in AXES:
            f = metrics.get('front_estimate', {}).get(a, {}) if 'front_estimate' in on_board \
                else {}
            r = metrics.get('relative_estimate', {}).get(a, {}) \
                if 'relative_estimate' in on_board else {}
            lines.append(f'| {a} | {_fmt(f.get("settling_time_s"), "s")} | '
                         f'{_fmt(f.get("overshoot_m"), "cm", 100)} | '
                         f'{_fmt(r.get("settling_time_s"), "s")} | '
                         f'{_fmt(r.get("max_error_m"), "cm", 100)} | '
                         f'{_fmt(r.get("rms_error_m"), "cm", 100, 2)} |')
    lines += ['', 'Settling 0.0 s: the error never left the band; —: the axis did not step, or '
              'the run ended outside the band.', '',
              'The paper reports each axis from its own step experiment; compare the row of '
              'the axis this scenario steps. See docs/reproduction.md for why simulation and '
              'flight differ.', '']
    return '\n'.join(lines)


def _draw_axis(ax_front, ax_rel, series: dict[str, Any], metrics: dict[str, Any], i: int,
               letters: str) -> None:
    """One axis of Figs. 6–8: front position (left) and relative position (right)."""
    a = AXES[i]
    t_ref, ref = series['front_reference']
    t_rr, rel_ref, default_rel = series['relative_reference']
    if 'front_truth' in series:
        t, p = series['front_truth']
        ax_front.plot(t, p[:, i], label='truth', color='k', lw=1.2)
        ax_front.step(t, piecewise_reference(t, t_ref, ref[:, :3])[:, i], where='post',
                      label='reference', color='tab:red', lw=1.0, ls='--')
    if 'front_estimate' in series:
        t, p, src = series['front_estimate']
        ax_front.plot(t, p[:, i], label=f'estimate ({src})', color='tab:blue', lw=0.8,
                      alpha=0.8)
    mf = metrics['front'][a]
    title = f'({letters[0]}) front {a.upper()} position'
    if mf.get('settling_time_s') is not None:
        title += f': settling {mf["settling_time_s"]:.1f} s'
    ax_front.set_title(title, fontsize=10)
    ax_front.set_ylabel(f'{a} [m]')
    ax_front.grid(alpha=0.3)
    if 'relative_truth' in series:
        t, p = series['relative_truth']
        ax_rel.plot(t, p[:, i], label='truth', color='k', lw=1.2)
        ax_rel.step(t, piecewise_reference(t, t_rr, rel_ref, default_rel)[:, i], where='post',
                    label='reference', color='tab:red', lw=1.0, ls='--')
    if 'relative_estimate' in series:
        t, p, src = series['relative_estimate']
        ax_rel.plot(t, p[:, i], label=f'estimate ({src})', color='tab:blue', lw=0.8, alpha=0.8)
    m = metrics['relative'][a]
    ax_rel.set_title(f'({letters[1]}) relative {a.upper()} position: max error '
                     f'{100 * (m["max_error_m"] or 0):.1f} cm, RMS '
                     f'{100 * (m["rms_error_m"] or 0):.2f} cm', fontsize=10)
    ax_rel.set_ylabel(f'{a} [m]')
    ax_rel.grid(alpha=0.3)


def write_plots(series: dict[str, Any], metrics: dict[str, Any], out: Path) -> list[Path]:
    """Figs. 6–8 style: ``positions.png`` (every axis: front position and relative position
    against time, reference, estimate and truth) and one ``axis_<a>.png`` per axis (the pair of
    panels the paper shows for the axis an experiment steps)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    name = metrics.get('scenario') or 'run'
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for i in range(len(AXES)):
        _draw_axis(axes[i, 0], axes[i, 1], series, metrics, i, ('ab', 'cd', 'ef')[i])
    for ax in axes[-1]:
        ax.set_xlabel('sim time [s]')
    axes[0, 0].legend(fontsize=8)
    axes[0, 1].legend(fontsize=8)
    fig.suptitle(f'{name}: front position and relative position', fontsize=12)
    fig.tight_layout()
    paths = [out / 'positions.png']
    fig.savefig(paths[0], dpi=90)
    plt.close(fig)
    for i, a in enumerate(AXES):
        fig, (ax_front, ax_rel) = plt.subplots(1, 2, figsize=(11, 3.6), sharex=True)
        _draw_axis(ax_front, ax_rel, series, metrics, i, 'ab')
        for ax in (ax_front, ax_rel):
            ax.set_xlabel('sim time [s]')
            ax.legend(fontsize=8)
        fig.suptitle(f'{name}: {a.upper()} axis', fontsize=11)
        fig.tight_layout()
        path = out / f'axis_{a}.png'
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def report_bag(bag_path: str | Path, out: Path | None = None, plots: bool = True
               ) -> dict[str, Any]:
    """Compute and write the report of one bag; returns the metrics."""
    path = resolve_bag_path(bag_path)
    bag_dir = path if path.is_dir() else path.parent
    out = Path(out) if out is not None else bag_dir.parent if bag_dir.name == 'bag' else bag_dir
    out.mkdir(parents=True, exist_ok=True)
    topics = ['/front/reference', '/rear/relative_reference', '/sim/front/pose',
              '/sim/relative_pose', '/front/odom', '/mocap/front/pose', '/mocap/rear/pose',
              '/rear/relative_pose', '/sim/scenario']
    from collab_uav_tools.bag_reader import bag_info
    present = [t for t in topics if t in bag_info(path).topics]
    bag = read_bag(path, present)
    series = load_series(bag)
    metrics = compute_metrics(series)
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2, sort_keys=True) + '\n')
    (out / 'report.md').write_text(markdown_report(metrics, str(path)))
    if plots:
        write_plots(series, metrics, out)
    return metrics
