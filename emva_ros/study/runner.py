"""Run a study's points on Dask distributed, keeping each result as it arrives.

With no scheduler address an embedded ``LocalCluster`` is started (one single-threaded
worker process per core, scheduler and dashboard on 127.0.0.1); with one, the points go to
that cluster. Each finished point is appended to ``points.jsonl`` in the study's folder
at once, so an interrupted study keeps everything finished and a rerun of the same study
runs only the points that are missing. ``table()`` is the study's table, one row per point
in point order.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from emva_ros.core.params import resolve_config
from emva_ros.study.point import run_point
from emva_ros.study.spec import Study

__all__ = ['Journal', 'run_study', 'local_cluster', 'StudyMismatch']

JOURNAL = 'points.jsonl'
STUDY_INFO = 'study.json'


class StudyMismatch(ValueError):
    """The output folder holds results of a different study."""


def code_digest(study: Study) -> str:
    """A hash of what else determines a study's results: the emva_ros package's sources
    and the configuration files beside its base (the bench settings, the actuator
    designs; not the other studies)."""
    import emva_ros
    h = hashlib.sha256()
    package = Path(emva_ros.__file__).parent
    files = sorted(package.rglob('*.py')) + sorted(resolve_config(study.base).parent
                                                   .glob('*.yaml'))
    for path in files:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@dataclass
class Journal:
    """``points.jsonl`` of a study folder: one JSON object per finished point."""

    folder: Path

    @property
    def path(self) -> Path:
        return self.folder / JOURNAL

    def open_for(self, study: Study) -> None:
        """Make the folder; refuse one that holds another study's results, or this
        study's run by other code or configuration (``code_digest``): resumed, its points
        would mix two versions of the bench."""
        self.folder.mkdir(parents=True, exist_ok=True)
        info = self.folder / STUDY_INFO
        mine = {'study': study.name, 'source': study.source,
                'fingerprint': study.fingerprint(), 'points': study.size(),
                'code': code_digest(study)}
        if info.exists():
            theirs = json.loads(info.read_text())
            if theirs.get('fingerprint') != mine['fingerprint']:
                raise StudyMismatch(
                    f'{self.folder}: holds results of another study ({theirs.get("source")}, '
                    f'fingerprint {theirs.get("fingerprint")}); choose another --out')
            if theirs.get('code') != mine['code']:
                raise StudyMismatch(
                    f'{self.folder}: holds results of this study run by other code or '
                    f'configuration (emva_ros sources and config files digest '
                    f'{theirs.get("code")}, now {mine["code"]}); choose another --out')
        else:
            info.write_text(json.dumps(mine, indent=2))

    def rows(self) -> dict[int, dict[str, Any]]:
        """Finished points by index (a last line cut short by a crash is skipped)."""
        out: dict[int, dict[str, Any]] = {}
        if not self.path.exists():
            return out
        for line in self.path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            out[int(row['point'])] = row
        return out

    def append(self, row: dict[str, Any]) -> None:
        """Write one finished point to disk now (flushed and synced)."""
        with self.path.open('a') as f:
            f.write(json.dumps(row) + '\n')
            f.flush()
            os.fsync(f.fileno())


def local_cluster(workers: int | None = None) -> Any:
    """An embedded LocalCluster on 127.0.0.1: ``workers`` single-threaded processes
    (default one per core), the dashboard on a free loopback port."""
    from distributed import LocalCluster
    return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, host='127.0.0.1', dashboard_address='127.0.0.1:0',
                        silence_logs=logging.ERROR)


def run_study(study: Study, folder: Path, scheduler: str | None = None,
              workers: int | None = None,
              on_point: Callable[[dict[str, Any], int, int], None] | None = None
              ) -> tuple[int, int]:
    """Run the points of ``study`` not yet in ``folder``'s journal; return (ran, total).

    ``on_point(row, done, total)`` is called as each point arrives (for a progress bar).
    KeyboardInterrupt cancels what is pending; what finished is kept."""
    from distributed import Client, as_completed
    journal = Journal(folder)
    journal.open_for(study)
    done = journal.rows()
    todo = [p for p in study.points() if p['point'] not in done]
    total = study.size()
    if not todo:
        return 0, total
    cluster = None if scheduler else local_cluster(workers)
    client = Client(scheduler or cluster, set_as_default=False)
    ran = 0
    try:
        tag = f'{study.fingerprint()}-{uuid.uuid4().hex[:8]}'
        futures = {client.submit(run_point, study, p, key=f'emva-{tag}-{p["point"]}',
                                 pure=False): p for p in todo}
        for future in as_completed(list(futures), loop=client.loop):
            row = collect(future, futures[future], study)
            journal.append(row)
            ran += 1
            if on_point is not None:
                on_point(row, len(done) + ran, total)
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return ran, total


def collect(future: Any, inputs: dict[str, Any], study: Study) -> dict[str, Any]:
    """The row of a finished future; a point Dask could not run (its workers died, say)
    becomes a row with its error, like a point that raised."""
    try:
        return future.result()
    except Exception as exc:
        return {**inputs, **{k: None for k in study.keep},
                'error': f'{type(exc).__name__}: {exc}', 'wall_s': None}
