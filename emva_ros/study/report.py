"""A study's table, figures and report.md: worst points and which parameter matters.

The table (``results.parquet`` and ``results.csv``, one row per point in point order) has
the point's inputs, then its figures, ``error`` and ``wall_s``. Sensitivity: for each
varied parameter, how strongly the points' p95 landing and seating speeds follow it:
|Spearman rank correlation| for a number, the correlation ratio (eta) for a name or an
actuator seed (a category); ranked by the larger of the two.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from emva_ros.study.spec import Study

__all__ = ['table', 'sensitivity', 'write_report']

TARGETS = ('landing_p95_m_s', 'seating_p95_m_s')
CATEGORICAL = ('controller', 'sensing', 'model', 'actuator_seed')


def table(rows: dict[int, dict[str, Any]], study: Study) -> Any:
    """The study's rows as a pandas DataFrame in point order, columns: point, inputs,
    figures kept, error, wall_s."""
    import pandas as pd
    inputs = ['point', *study.fixed, *study.varied]
    columns = inputs + list(study.keep) + ['timing_problem', 'error', 'wall_s']
    frame = pd.DataFrame([rows[k] for k in sorted(rows)], columns=columns)
    return frame.reset_index(drop=True)


def _eta(groups: Any, y: Any) -> float:
    """Correlation ratio of ``y`` over categories ``groups`` (0: no effect, 1: all)."""
    total = float(((y - y.mean()) ** 2).sum())
    if total == 0.0:
        return 0.0
    between = sum(len(g) * (g.mean() - y.mean()) ** 2 for _, g in y.groupby(groups))
    return math.sqrt(float(between) / total)


def sensitivity(frame: Any, study: Study) -> list[tuple[str, dict[str, float | None]]]:
    """(parameter, {target: strength}) for each varied parameter, strongest first."""
    from scipy.stats import spearmanr
    out = []
    for name in study.varied:
        scores: dict[str, float | None] = {}
        for target in TARGETS:
            if target not in frame:
                continue
            ok = frame[[name, target]].dropna()
            if len(ok) < 3 or ok[name].nunique() < 2 or ok[target].nunique() < 2:
                scores[target] = None
                continue
            x, y = ok[name], ok[target].astype(float)
            if categorical(name, x):
                scores[target] = _eta(x, y)
            else:
                scores[target] = abs(float(spearmanr(x.astype(float), y).statistic))
        out.append((name, scores))
    return sorted(out, key=lambda item: -max([v for v in item[1].values() if v is not None],
                                             default=-1.0))


def categorical(name: str, values: Any) -> bool:
    """Whether a varied parameter is a category (a name, a seed), not a number."""
    from pandas.api.types import is_numeric_dtype
    return name in CATEGORICAL or not is_numeric_dtype(values)


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return '-'
    if isinstance(v, float):
        return f'{v:.4g}'
    return str(v)


def markdown_table(frame: Any, columns: list[str]) -> list[str]:
    """Rows of ``frame`` as a markdown table of ``columns``."""
    lines = ['| ' + ' | '.join(columns) + ' |', '|' + '---|' * len(columns)]
    for _, r in frame.iterrows():
        lines.append('| ' + ' | '.join(_fmt(r[c]) for c in columns) + ' |')
    return lines


SUMMARY = (  # (column, figure of each point, statistic over the points)
    ('landing median', 'landing_median_m_s', 50), ('landing p95', 'landing_p95_m_s', 95),
    ('landing max', 'landing_max_m_s', 100), ('seating median', 'seating_median_m_s', 50),
    ('seating p95', 'seating_p95_m_s', 95), ('seating max', 'seating_max_m_s', 100),
    ('5-95 % p95 [ms]', 'transition_p95_ms', 95), ('timing p95 [deg]', 'timing_p95_deg', 95),
    ('face bounce p95 [mm]', 'face_bounce_p95_mm', 95),
    ('re-contact p95', 'face_bounce_velocity_p95_m_s', 95),
    ('energy [J/cycle]', 'energy_per_cycle_j', 50))


def group_summary(frame: Any, by: list[str]) -> Any:
    """Per group of ``by``: points; landing and seating speed [m/s] as the median over the
    points of each point's median, the 95th percentile of each point's p95 and the largest
    maximum; 5-95 % time, |timing error|, face bounce height and re-contact speed (p95
    of the points' p95), energy per cycle (median); failed catches of all events, and the
    points with one; caught transitions that never came to rest."""
    import pandas as pd
    ok = frame[frame['error'].isna()]
    rows = []
    for key, g in ok.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        row: dict[str, Any] = dict(zip(by, key))
        row['points'] = len(g)
        for name, column, q in SUMMARY:
            if column in g:
                xs = g[column].dropna().astype(float)
                row[name] = float(np.percentile(xs, q)) if len(xs) else None
        if 'failed_catches' in g and 'events' in g:
            row['failed catches'] = f"{int(g['failed_catches'].sum())}/{int(g['events'].sum())}"
            row['points with one'] = int((g['failed_catches'] > 0).sum())
        if 'unsettled' in g:
            row['unsettled'] = int(g['unsettled'].sum())
        rows.append(row)
    return pd.DataFrame(rows)


def write_figures(frame: Any, study: Study, folder: Path) -> list[str]:
    """Histograms of the points' p95 landing and seating (by controller where varied) and
    each against each varied number; the PNG names."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    ok = frame[frame['error'].isna()]
    names = []
    targets = [t for t in TARGETS if t in ok]
    if not targets or ok.empty:
        return names
    split = 'controller' if 'controller' in study.varied else None
    groups = list(ok.groupby(split)) if split else [('all', ok)]
    fig, axes = plt.subplots(1, len(targets), figsize=(5 * len(targets), 3.6), squeeze=False)
    for ax, t in zip(axes[0], targets):
        top = max(float(ok[t].max()), 1e-3)
        bins = np.linspace(0.0, top, 30)
        for label, g in groups:
            ax.hist(g[t].dropna().astype(float), bins=bins, histtype='step', lw=1.5,
                    label=str(label))
        ax.set_xlabel(t.replace('_m_s', ' [m/s]').replace('_', ' '))
        ax.set_ylabel('points')
        ax.axvline(0.2, color='0.5', ls=':', lw=1)
        ax.legend(fontsize=8)
    fig.suptitle(f'{study.name}: per point, {study.cycles} cycles each')
    fig.tight_layout()
    fig.savefig(folder / 'histograms.png', dpi=110)
    plt.close(fig)
    names.append('histograms.png')
    for name in study.varied:
        if categorical(name, ok[name]):
            continue
        fig, axes = plt.subplots(1, len(targets), figsize=(5 * len(targets), 3.4),
                                 squeeze=False)
        for ax, t in zip(axes[0], targets):
            for label, g in groups:
                ax.plot(g[name].astype(float), g[t].astype(float), '.', ms=4,
                        label=str(label))
            ax.set_xlabel(name)
            ax.set_ylabel(t.replace('_m_s', ' [m/s]').replace('_', ' '))
            ax.legend(fontsize=8)
        fig.tight_layout()
        png = f'vs_{name.replace(".", "_")}.png'
        fig.savefig(folder / png, dpi=110)
        plt.close(fig)
        names.append(png)
    return names


def write_report(rows: dict[int, dict[str, Any]], study: Study, folder: Path) -> Path:
    """Write results.parquet, results.csv, the figures and report.md; report.md's path."""
    frame = table(rows, study)
    frame.to_csv(folder / 'results.csv', index=False)
    frame.to_parquet(folder / 'results.parquet', index=False)
    pngs = write_figures(frame, study, folder)
    failed = frame[frame['error'].notna()]
    lines = [f'# Study {study.name}', '',
             f'{study.source}: {len(frame)} of {study.size()} points, {study.cycles} cycles '
             f'each after {study.warmup_cycles} warm-up, mode {study.mode}, seed '
             f'{study.seed}; {len(failed)} points raised.', '',
             f'Fixed: {", ".join(f"{k} = {v}" for k, v in study.fixed.items()) or "none"}.',
             f'Varied: {", ".join(study.varied) or "none"}.', '']
    late = frame['timing_problem'].notna().sum()
    if late:
        lines += [f'{late} points ask for a valve timing their law\'s planned flights cannot '
                  'meet (column timing_problem; their timing errors are the consequence).',
                  '']
    by = [n for n in ('controller', 'rpm', 'sensing') if n in study.varied]
    if by:
        lines += [f'## By {", ".join(by)}', '',
                  'Landing and seating speed [m/s]: median = the median over the group\'s '
                  'points of each point\'s median, p95 = the 95th percentile of each '
                  'point\'s p95, max = the largest; 5-95 % time, |timing error| and face '
                  'bounce height (the largest separation from the target face between '
                  'two contacts, per event) and re-contact speed (the hardest contact with '
                  'the face after the first, per event; m/s): p95 of the points\' p95; '
                  'energy: median; failed catches: of all scored events; unsettled: caught '
                  'transitions whose armature never came to rest on its face before the '
                  'next one.',
                  '']
        g = group_summary(frame, by)
        lines += markdown_table(g, list(g.columns)) + ['']
    key = 'landing_max_m_s' if 'landing_max_m_s' in frame else study.keep[0]
    worst = frame[frame['error'].isna()].sort_values(key, ascending=False).head(10)
    cols = ['point', *study.varied] + [k for k in ('landing_max_m_s', 'seating_max_m_s',
                                                   'failed_catches', 'timing_max_deg')
                                       if k in frame]
    lines += [f'## Worst points (by {key})', ''] + markdown_table(worst, cols) + ['']
    lines += ['## Sensitivity', '',
              '|Spearman rho| for a number, eta for a category, of each varied parameter '
              'against the points\' p95 landing and seating speed.', '',
              '| parameter | ' + ' | '.join(TARGETS) + ' |', '|---|' + '---|' * len(TARGETS)]
    for name, scores in sensitivity(frame, study):
        lines.append(f'| {name} | ' + ' | '.join(_fmt(scores.get(t)) for t in TARGETS) + ' |')
    if len(failed):
        lines += ['', '## Points that raised', ''] + markdown_table(
            failed.head(20), ['point', *study.varied, 'error'])
    lines += [''] + [f'![{p}]({p})' for p in pngs]
    path = folder / 'report.md'
    path.write_text('\n'.join(lines) + '\n')
    return path
