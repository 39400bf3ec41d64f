"""The learning loop end to end: sample -> assess on patches -> dataset -> regression -> report.

`generate` fills (or resumes) a dataset folder; `learn` does that and then fits the models and
writes ``model.json``, ``summary.json`` and ``timings.md`` beside the dataset, and returns the
arrays of Fig. 9 (`figure.mobility_figure`) for the caller to draw (`tracktrav learn` writes
``fig9.png`` with `tracktrav.viz.learn.plot_mobility`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._deprecated import renamed_field
from ..errors import InputError
from ..options import AssessOptions
from ..pipeline import SCHEDULES
from ..robot.model import RobotModel
from . import report
from .ceiling import DEFAULT_REPLICATES, ceiling_specs, default_groups, measure_noise_ceiling
from .dataset import DatasetFolder, Manifest, dataset_lock, open_dataset, robot_hash, write_json
from .engines import check_engine, make_engine
from .patches import SAMPLERS, FeatureRanges, check_ranges, sample_specs
from .figure import MobilityFigure, mobility_figure
from .calibration import BAND_LEVELS, check_band_levels
from .fit import fit_model
from .model import MobilityModel
from .samples import ASSESS, STAGE_MS, STAGE_NAMES, SampleTask, evaluator_name
from .window import envelope_geometry

DEFAULT_SAMPLES = 5000
#: Bounds of the automatic chunk size (samples per written file; see `auto_chunk`).
MIN_CHUNK, MAX_CHUNK, TARGET_CHUNKS = 128, 8192, 50


def auto_chunk(samples: int, workers: int) -> int:
    """Samples per chunk when none is given: about `TARGET_CHUNKS` chunks (the progress bar's steps;
    an interruption loses at most the chunks in flight) of `MIN_CHUNK` to `MAX_CHUNK` samples (a
    file per 100 samples made writing and resuming 10,000 files for a million), rounded up to whole
    quasi-static mosaics per worker (`samples.MOSAIC_SIDE` squared)."""
    from .samples import MOSAIC_SIDE

    unit = MOSAIC_SIDE * MOSAIC_SIDE * max(1, int(workers))
    size = min(max(int(samples) // TARGET_CHUNKS, MIN_CHUNK), MAX_CHUNK)
    return max(unit, -(-size // unit) * unit)


def check_samples(samples) -> int:
    """The sample count as an int >= 1, or `InputError`."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"samples must be an integer >= 1, got {samples!r}")
    return int(samples)


MIN_RESOLUTION, MAX_RESOLUTION = 1e-3, 0.5  # m per patch cell


def check_resolution(resolution, robot: RobotModel, chunk_size: int, options: AssessOptions) -> float:
    """The patch resolution as a float in [`MIN_RESOLUTION`, `MAX_RESOLUTION`] m whose patches fit in
    memory, or `InputError` (before any file is created)."""
    from .._checks import check_finite_float, check_memory
    from .patches import patch_half_size

    value = check_finite_float(resolution, "resolution")
    if not MIN_RESOLUTION <= value <= MAX_RESOLUTION:
        raise InputError(f"resolution must be in [{MIN_RESOLUTION:g}, {MAX_RESOLUTION:g}] m per cell, got {value:g}")
    side = 2 * patch_half_size(robot.reach, options.patch_margin, value) / value + 1
    # a chunk's patches and their mosaic, as float64, plus the solvers' per-cell scratch (~8 arrays)
    check_memory(chunk_size * side * side * 8 * 8, f"patches of {side:.0f} x {side:.0f} cells at {value:g} m "
                 f"for chunks of {chunk_size}", "use a coarser --resolution or a smaller --chunk")
    return value


@dataclass
class GenerateStats:
    """What one `generate` call did: samples requested, already there, written now, and where the
    time went, in ms.

    ``wall_ms`` runs from the engine being up to the last chunk written; ``first_chunk_ms`` and
    ``first_chunk`` (samples) tell the warm-up (worker start, imports, JIT) apart from the steady rate.
    ``stage_ms``: where the time went, {"patch", "features", "solve", "rows": ms summed over the
    workers (`samples.STAGE_NAMES`), "write": ms this process spent writing chunks};
    ``first_chunk_stage_ms`` the same for the first chunk alone (it holds the warm-up).
    ``seconds``, ``first_chunk_seconds``, ``stage_seconds`` and ``first_chunk_stage_seconds``, the
    same in seconds, are deprecated aliases for one release.
    """

    requested: int
    existing: int
    written: int
    wall_ms: float
    first_chunk: int = 0
    first_chunk_ms: float = 0.0
    stage_ms: dict = field(default_factory=lambda: dict.fromkeys((*STAGE_NAMES, "write"), 0.0))
    first_chunk_stage_ms: dict = field(default_factory=dict)

    @property
    def steady_stage_ms(self) -> dict:
        """Milliseconds per sample of each stage after the first chunk ({} with a single chunk)."""
        rest = self.written - self.first_chunk
        if rest <= 0 or not self.first_chunk_stage_ms:
            return {}
        return {k: (v - self.first_chunk_stage_ms.get(k, 0.0)) / rest for k, v in self.stage_ms.items()}

    @property
    def samples_per_s(self) -> float:
        return 1e3 * self.written / self.wall_ms if self.wall_ms > 0 else float("nan")

    @property
    def steady_samples_per_s(self) -> float:
        """Rate after the first chunk (NaN with a single chunk)."""
        rest, dt = self.written - self.first_chunk, self.wall_ms - self.first_chunk_ms
        return 1e3 * rest / dt if rest > 0 and dt > 0 else float("nan")


for _old, _new in (("seconds", "wall_ms"), ("first_chunk_seconds", "first_chunk_ms"), ("stage_seconds", "stage_ms"),
                   ("first_chunk_stage_seconds", "first_chunk_stage_ms")):
    renamed_field(GenerateStats, _old, _new, "one time unit: milliseconds", scale=1e-3)
del _old, _new


def generate(robot: RobotModel, out_dir, samples: int = DEFAULT_SAMPLES, *, method: str = "physics",
             engine: str = "local", address: str | None = None, workers: int | None = None, seed: int = 0,
             sampler: str = "sobol", ranges: FeatureRanges | None = None, resolution: float = 0.05,
             options: AssessOptions | None = None, format: str = "parquet", chunk_size: int | None = None,
             evaluator: str | Callable = ASSESS, repair: bool = False,
             progress: Callable[[int, int], None] | None = None) -> tuple[DatasetFolder, GenerateStats]:
    """Make sure ``out_dir`` holds samples 0 .. ``samples`` - 1; evaluate only those missing.

    Parameters
    ----------
    robot : RobotModel
    out_dir : path of the dataset folder (created; reopened to resume).
    samples : number of samples (>= 1).
    method : ``physics`` or ``quasistatic``. engine : ``local`` or ``ray`` (``address`` for ray).
    workers : processes / Ray CPUs (default: every core; for quasi-static samples on the local
        engine, this one process, whose numba kernels already use every core: a pool of processes
        there costs seconds of start-up and oversubscribes the cores).
    seed : the run's seed; the same seed gives the same dataset (timing columns aside).
    sampler : ``sobol``, ``halton`` or ``uniform``. ranges : FeatureRanges (default: the paper's).
    resolution : m per patch cell. options : AssessOptions. format : ``parquet`` or ``csv``.
    chunk_size : samples written per chunk (an interruption loses at most the chunks in flight);
        default `auto_chunk`.
    evaluator : ``"assess"`` (the pipeline) or a callable with `tracktrav.assess`'s signature that
        stands in for it (see `samples.SampleTask`); the manifest records its name.
    repair : move unreadable chunks into ``damaged/`` and recompute their rows.
    progress : called with (done, total) after each chunk.

    Raises
    ------
    InputError
        Bad counts or ranges, or a folder holding another dataset (see `open_dataset`).
    """
    samples = check_samples(samples)
    check_engine(engine, workers, address)
    if workers is None and engine == "local" and evaluator == ASSESS \
            and method in SCHEDULES and not SCHEDULES[method].processes:  # the stabiliser threads itself
        workers = 1
    if chunk_size is None:
        from .engines import check_workers

        chunk_size = auto_chunk(samples, check_workers(workers))
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise InputError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if sampler not in SAMPLERS:
        raise InputError(f"unknown sampler {sampler!r}; expected one of {', '.join(SAMPLERS)}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    ranges = check_ranges(ranges or FeatureRanges(), robot.reach)
    resolution = check_resolution(resolution, robot, chunk_size, options or AssessOptions())
    options = options or AssessOptions()
    task = SampleTask(robot=robot, method=method, options=options, resolution=float(resolution), evaluator=evaluator)
    manifest = Manifest(robot_name=robot.name, robot_hash=robot_hash(robot), seed=int(seed), method=method,
                        sampler=sampler, ranges=ranges, resolution=float(resolution),
                        options=dataclasses.asdict(options), format=format, evaluator=evaluator_name(evaluator))
    with dataset_lock(out_dir):
        return _generate_locked(out_dir, manifest, task, samples, ranges, sampler, seed, chunk_size, engine,
                                workers, address, repair, progress)


def _generate_locked(out_dir, manifest, task, samples, ranges, sampler, seed, chunk_size, engine, workers, address,
                     repair, progress):
    folder = open_dataset(out_dir, manifest, repair=repair)
    done = folder.done()
    todo = np.setdiff1d(np.arange(samples), done)
    existing = samples - len(todo)
    stats = GenerateStats(samples, existing, 0, 0.0)
    if progress:
        progress(existing, samples)
    if len(todo) == 0:
        return folder, stats
    specs = sample_specs(todo, ranges, sampler=sampler, seed=int(seed))
    chunks = [specs[k:k + chunk_size] for k in range(0, len(specs), chunk_size)]
    start = time.perf_counter()
    with make_engine(engine, workers, address) as runner:
        start = time.perf_counter()
        for columns in runner.map_chunks(task, chunks):
            for stage, ms in columns.pop(STAGE_MS, {}).items():
                stats.stage_ms[stage] += ms
            written = time.perf_counter()
            folder.write_chunk(columns)
            stats.stage_ms["write"] += 1e3 * (time.perf_counter() - written)
            stats.written += len(columns["index"])
            if not stats.first_chunk:
                stats.first_chunk, stats.first_chunk_ms = stats.written, 1e3 * (time.perf_counter() - start)
                stats.first_chunk_stage_ms = dict(stats.stage_ms)
            if progress:
                progress(existing + stats.written, samples)
        stats.wall_ms = 1e3 * (time.perf_counter() - start)
    return folder, stats


@dataclass
class LearnResult:
    """Everything `learn` made: the dataset folder, this run's counts, the model, the summary, the
    files written ({"model", "summary", "timings": path}) and, unless ``figure=False``, the arrays of
    Fig. 9 (`MobilityFigure`)."""

    folder: Path
    stats: GenerateStats
    model: MobilityModel
    summary: dict
    paths: dict
    figure: MobilityFigure | None = None


def learn(robot: RobotModel, out_dir, samples: int = DEFAULT_SAMPLES, *, figure: bool = True,
          test_fraction: float = 0.2, ceiling_groups: int | None = None,
          ceiling_replicates: int = DEFAULT_REPLICATES, band_levels=BAND_LEVELS, **kwargs) -> LearnResult:
    """`generate`, then fit the models on the first ``samples`` rows and write the reports.

    Unless ``ceiling_groups`` is 0 the noise ceiling of every target (`ceiling.measure_noise_ceiling`,
    ``ceiling_groups`` (default `ceiling.default_groups`) x ``ceiling_replicates`` extra patches,
    evaluated in this process, not stored in the dataset) is written beside the held-out R^2
    (``metrics[target]["ceiling"]``, ``"ceiling_se"``) and in ``summary.json`` (``noise_ceiling``).

    ``band_levels`` (low, high), 0 < low < high < 1, are the quantile levels of the calibrated band.

    Writes into ``out_dir``: ``model.json`` (`MobilityModel`), ``summary.json`` (held-out
    accuracy, Table 1-style timings beside the paper's, the machine, the run's counts) and
    ``timings.md``; with ``figure``, the result carries Fig. 9's arrays (drawing them is the caller's:
    `tracktrav.viz.learn.plot_mobility`). Keyword arguments go to `generate`.
    """
    band_levels = check_band_levels(band_levels)  # bad levels fail before the long run
    if ceiling_groups is None:
        ceiling_groups = default_groups(check_samples(samples), ceiling_replicates)
    if ceiling_groups:  # bad counts fail before the long run
        ceiling_specs(kwargs.get("ranges") or FeatureRanges(), ceiling_groups, ceiling_replicates)
    folder, stats = generate(robot, out_dir, samples, **kwargs)
    columns = folder.read(limit=check_samples(samples))
    m = folder.manifest
    model = fit_model(columns, robot_name=robot.name, robot_hash=m.robot_hash, method=m.method, ranges=m.ranges,
                      window_half_size=robot.reach, envelope=envelope_geometry(robot), test_fraction=test_fraction,
                      seed=m.seed, flipper_limits={f.name: f.limits for f in robot.flippers},
                      band_levels=band_levels)
    ceiling = None
    if ceiling_groups:
        task = SampleTask(robot=robot, method=m.method, options=kwargs.get("options") or AssessOptions(),
                          resolution=m.resolution, evaluator=kwargs.get("evaluator", ASSESS))
        start = time.perf_counter()
        per_target = measure_noise_ceiling(task, m.ranges, ceiling_groups, ceiling_replicates, seed=m.seed)
        ceiling = {"groups": int(ceiling_groups), "replicates": int(ceiling_replicates),
                   "wall_ms": 1e3 * (time.perf_counter() - start), "targets": per_target}
        for name, metric in model.metrics.items():
            metric["ceiling"] = per_target.get(name, {}).get("ceiling")
            metric["ceiling_se"] = per_target.get(name, {}).get("ceiling_se")
    model.info.update(seed=m.seed, sampler=m.sampler, samples=int(samples), evaluator=m.evaluator)
    timings = report.timing_table(columns)
    summary = {"robot": {"name": robot.name, "hash": m.robot_hash}, "method": m.method, "seed": m.seed,
               "sampler": m.sampler, "ranges": m.ranges.to_dict(), "samples": int(samples),
               "valid": int(np.asarray(columns["valid"], bool).sum()),
               "converged": int(np.asarray(columns["converged"], bool).sum()),
               "tipped": int(model.info.get("n_tipped", 0)),
               "this_run": {"written": stats.written, "existing": stats.existing, "wall_ms": stats.wall_ms,
                            "samples_per_s": stats.samples_per_s,
                            "steady_samples_per_s": stats.steady_samples_per_s,
                            "first_chunk_ms": stats.first_chunk_ms,
                            "stage_ms": stats.stage_ms,
                            "first_chunk_stage_ms": stats.first_chunk_stage_ms,
                            "steady_stage_ms_per_sample": stats.steady_stage_ms},
               "accuracy": model.metrics, "band_levels": list(band_levels),
               "noise_ceiling": ceiling, "timings_ms": timings, "machine": report.machine()}
    out = Path(out_dir)
    paths = {"model": out / "model.json", "summary": out / "summary.json", "timings": out / "timings.md"}
    model.save(paths["model"])
    write_json(paths["summary"], summary)
    from .._files import write_text_atomic
    from .calibration import band_label

    write_text_atomic(paths["timings"], report.markdown_timing_table(timings, report.machine_line())
                      + f"\nHeld-out accuracy and the calibrated {band_label(band_levels)} band (target coverage "
                      f"{band_levels[1] - band_levels[0]:.2f} ± 0.05):\n\n"
                      + report.markdown_accuracy_table(model.metrics), "timings")
    return LearnResult(out, stats, model, summary, paths, mobility_figure(columns, model) if figure else None)
