"""The map engine: points to runs, runs to workers in chunks, results to the journal.

A map is a list of points, each a configuration (the base one with some fields
set). Each point becomes a run (:class:`~antibacklash_ros.mapping.evaluate.Run`):
its centre-distance errors are taken out as a preload error
(:func:`antibacklash_ros.model.errors.preload_error`), which shifts the DTE run's
preload and the minimum preload found, so that points that differ only in
those errors share one run. Runs are grouped by what their simulator is built
from (everything but the torque and the preload) and handed to the executor in
chunks, so that a worker builds the exponential tables of a speed once for the
whole chunk; each run stays independent of the others (results do not depend on
the chunking, the worker or the order, which the tests check bit for bit).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from antibacklash_ros.config import replace_fields, to_mapping
from antibacklash_ros.mapping.evaluate import (
    SHIFTED_BY_PRELOAD_ERROR,
    MapSettings,
    Quantity,
    Run,
    _static_part,
    evaluate_chunk,
)
from antibacklash_ros.model.errors import preload_error

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from antibacklash_ros.config import Config
    from antibacklash_ros.mapping.journal import Journal

__all__ = ['MapResult', 'Point', 'describe', 'model_fingerprint', 'point_key', 'run_map']

CHUNKS_PER_WORKER = 4
"""Chunks per worker a large group is cut into, for balance."""


@dataclass(frozen=True)
class Point:
    """One point of a map.

    Attributes:
        values: The fields that vary (axes, random draws), by column name.
        config: The whole configuration of the point.
    """

    values: dict[str, Any]
    config: Config


@dataclass
class MapResult:
    """A finished (or interrupted) map.

    Attributes:
        points: The points, in order.
        results: Their results (None for a point not finished).
        preload_errors: Preload error of each point from its centre distances [m].
        resumed: Points taken from the journal.
        runs: Runs computed now.
        diagnostics: Per computed run: ``pid``, ``seconds``, ``compiled``.
    """

    points: list[Point]
    results: list[dict[str, float] | None]
    preload_errors: list[float]
    resumed: int = 0
    runs: int = 0
    diagnostics: list[dict[str, Any]] = field(default_factory=list)


def model_fingerprint() -> str:
    """Digest of the model's and the map evaluation's source: a journal from other code is not reused."""
    here = Path(__file__).resolve().parent
    files = sorted((here.parent / 'model').rglob('*.py')) + [here / 'evaluate.py']
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _file_digest(name: str) -> str:
    try:
        stat = Path(name).stat()
    except OSError:
        return 'unreadable'
    return _file_digest_of(name, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=256)
def _file_digest_of(name: str, mtime_ns: int, size: int) -> str:
    """The file's digest, read once per version of it (not once per point)."""
    try:
        return hashlib.sha256(Path(name).read_bytes()).hexdigest()
    except OSError:
        return 'unreadable'


_SECTION_TEXT: dict[int, tuple[Any, str]] = {}
"""JSON text of configuration sections by ``id`` (each held with its section, so the id stays its)."""


def _section_text(section: Any) -> str:
    """JSON of one configuration section as ``json.dumps(to_mapping(config), sort_keys=True)``
    writes it inside the whole. The points of a map share most section objects (replace_fields
    keeps the ones it does not change), so each is written once."""
    held = _SECTION_TEXT.get(id(section))
    if held is not None and held[0] is section:
        return held[1]
    if len(_SECTION_TEXT) >= 1 << 16:
        _SECTION_TEXT.clear()
    text = json.dumps(to_mapping(section), sort_keys=True, allow_nan=True)
    _SECTION_TEXT[id(section)] = (section, text)
    return text


_CONFIG_SLOT = '\x00config'
"""Stands for the configuration in the key's JSON until its text is put in (JSON writes it as
a \\u0000 escape, which no other value of a key holds)."""


@functools.lru_cache(maxsize=1)
def _section_names() -> tuple[tuple[str, str], ...]:
    from antibacklash_ros.config import Config

    return tuple((n, json.dumps(n)) for n in sorted(f.name for f in dataclasses.fields(Config)))


def _config_text(config: Config) -> str:
    return '{' + ', '.join([f'{quoted}: {_section_text(getattr(config, n))}' for n, quoted in _section_names()]) + '}'


def _digest(config: Config, extra: dict[str, Any]) -> str:
    """sha256 of ``json.dumps({'config': to_mapping(config), 'files': ..., **extra}, sort_keys=True,
    allow_nan=True)`` (the journal's key format), the configuration's text made section by section
    (a 10^5-point map spent a minute here before its first point; ``test_map_resume`` holds the
    text to that formula)."""
    files = {}
    for mesh in (config.stiffness.pinion_pinion, config.stiffness.rack_pinion):
        if mesh.table_file:
            files[mesh.table_file] = _file_digest(mesh.table_file)
    if config.errors.spacing_file:
        files[config.errors.spacing_file] = _file_digest(config.errors.spacing_file)
    text = json.dumps({'config': _CONFIG_SLOT, 'files': files, **extra}, sort_keys=True, allow_nan=True)
    slot = json.dumps(_CONFIG_SLOT)
    if text.count(slot) != 1:
        raise RuntimeError('a map key holds the configuration placeholder twice')
    return hashlib.sha256(text.replace(slot, _config_text(config)).encode()).hexdigest()


def point_key(config: Config, settings: MapSettings, fingerprint: str) -> str:
    """The journal key of a point: a digest of its configuration (and data files), settings and model."""
    return _digest(config, {'settings': settings.to_mapping(), 'model': fingerprint})


_RATIO_CACHE: dict[tuple, float] = {}


def _preload_error(config: Config) -> float:
    if not any(config.errors.centre_distance):
        return 0.0
    from antibacklash_ros.model.mechanism import Mechanism

    part = _static_part(config)
    if part not in _RATIO_CACHE:
        _RATIO_CACHE[part] = Mechanism.from_config(config).preload_ratio
    return preload_error(config, _RATIO_CACHE[part])


def _run_for(point: Point, error: float, settings: MapSettings, fingerprint: str) -> Run:
    config = point.config
    if any(config.errors.centre_distance):
        config = replace_fields(config, {'errors.centre_distance': [0.0] * 4})
    delta1 = config.preload.delta1 + error
    extra = {'settings': settings.to_mapping(), 'model': fingerprint}
    if Quantity.DTE in settings.quantities:
        extra['delta1'] = repr(delta1)  # the bisection does not read it
    return Run(config, delta1, settings, _digest(config, extra))


def _chunks(runs: list[Run], workers: int) -> list[list[Run]]:
    groups: dict[tuple, list[Run]] = {}
    for run in runs:
        groups.setdefault(_static_part(run.config), []).append(run)
    size = max(1, math.ceil(len(runs) / (CHUNKS_PER_WORKER * max(1, workers))))
    chunks = []
    for group in groups.values():
        parts = math.ceil(len(group) / size)
        step = math.ceil(len(group) / parts)
        chunks.extend(group[i:i + step] for i in range(0, len(group), step))
    return chunks


def _shift(result: dict[str, float], error: float) -> dict[str, float]:
    if error == 0.0:
        return dict(result)
    out = dict(result)
    for name in SHIFTED_BY_PRELOAD_ERROR:
        if name in out:
            out[name] = out[name] - error
    return out


def run_map(
    points: Sequence[Point],
    settings: MapSettings,
    executor: Any,
    journal: Journal | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MapResult:
    """Compute every point of a map that the journal does not already hold.

    Args:
        points: The points.
        settings: What each point computes.
        executor: Where runs go (``mapping.executors``): ``submit`` and ``as_completed``.
        journal: Finished points are taken from it and added to it; None: nothing kept.
        progress: Called with (points finished now, points to compute now) as runs come back.

    Returns:
        The results in the order of ``points``.

    Raises:
        KeyboardInterrupt: After cancelling what had not started; the journal keeps
            every point that finished.
    """
    fingerprint = model_fingerprint()
    points = list(points)
    errors = [_preload_error(p.config) for p in points]
    keys = [point_key(p.config, settings, fingerprint) for p in points]
    results: list[dict[str, float] | None] = [None] * len(points)
    out = MapResult(points, results, errors)
    todo: dict[str, list[int]] = {}
    runs: dict[str, Run] = {}
    for i, (point, key) in enumerate(zip(points, keys)):
        if journal is not None and key in journal.done:
            results[i] = journal.done[key]
            out.resumed += 1
            continue
        run = _run_for(point, errors[i], settings, fingerprint)
        todo.setdefault(run.key, []).append(i)
        runs.setdefault(run.key, run)
    pending = sum(len(v) for v in todo.values())
    finished = 0
    if progress is not None:
        progress(0, pending)
    chunks = _chunks(list(runs.values()), getattr(executor, 'workers', 1))
    futures = [executor.submit(evaluate_chunk, chunk) for chunk in chunks]
    try:
        for future in executor.as_completed(futures):
            for run_key, result, diag in future.result():
                out.runs += 1
                out.diagnostics.append(diag)
                for i in todo[run_key]:
                    results[i] = _shift(result, errors[i])
                    if journal is not None:
                        journal.add(keys[i], _plain(points[i].values), results[i], sync=False)
                    finished += 1
            if journal is not None:
                journal.sync()
            if progress is not None:
                progress(finished, pending)
    except BaseException:
        executor.cancel(futures)
        raise
    return out


def _plain(values: dict[str, Any]) -> dict[str, Any]:
    return {k: (float(v) if isinstance(v, float) else v) for k, v in values.items()}


def describe(settings: MapSettings) -> dict[str, Any]:
    """Settings and model identity for a table's metadata."""
    return {**settings.to_mapping(), 'model': model_fingerprint()}

