"""The conversion engine every converter shares: parallel loading, resampling, labels, logging, writing.

A converter lists its samples as picklable tasks and supplies a `load(task) -> Loaded` function; the engine
runs it in worker processes (with one worker, in a thread that reads ahead of the writer), keeps the source
order, skips (and logs) bad samples, and streams the rest into a `GraspWriter`.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from itertools import islice
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from graspdata.errors import GraspDataError, SampleError
from graspdata.format import GraspWriter, Plan, encode_images
from graspdata.labels import fill_depth
from graspdata.output import Report, check_writable
from graspdata.sample import Grasps, Sample


@dataclass
class Loaded:
    """What a converter's loader returns for one task: the sample and the warnings about dropped parts."""

    sample: Sample
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # facts for /log that are no problem: never fatal


@dataclass
class ConvertOptions:
    """Options common to every converter (the command-line flags of `graspdata convert KIND`)."""

    workers: int | None = None
    limit: int | None = None
    size: tuple[int, int] | None = None
    strict: bool = False
    quality_mode: str = "full"
    compression: str = "auto"  # one of graspdata.format.COMPRESSIONS
    progress: bool = True


@dataclass
class Target:
    """How the output file is described: everything the writer needs besides the samples."""

    depth_kind: str
    sources: list[dict[str, Any]]
    instance_mask_method: str = "none"
    attrs: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)  # known before loading (e.g. a fallback); logged first


def resample(sample: Sample, size: tuple[int, int]) -> Sample:
    """Resize a raw sample to (H, W); corners and intrinsics follow (pixel centres at integers)."""
    h, w = sample.size
    if (h, w) == tuple(size):
        return sample
    sy, sx = size[0] / h, size[1] / w
    dsize = (size[1], size[0])
    scale = np.array([sx, sy])
    corners = (sample.grasps.corners.astype(np.float64) + 0.5) * scale - 0.5
    g = sample.grasps
    sample.grasps = Grasps.from_corners(corners, g.positive, g.instance, g.score)
    sample.rgb = cv2.resize(sample.rgb, dsize, interpolation=cv2.INTER_AREA)
    sample.depth = cv2.resize(sample.depth, dsize, interpolation=cv2.INTER_NEAREST_EXACT)
    if sample.instance_mask is not None:
        sample.instance_mask = cv2.resize(sample.instance_mask, dsize, interpolation=cv2.INTER_NEAREST_EXACT)
    if sample.camera_K is not None:
        k = np.array(sample.camera_K, np.float64)
        k[0, :] *= sx
        k[1, :] *= sy
        k[0, 2] += 0.5 * sx - 0.5
        k[1, 2] += 0.5 * sy - 0.5
        sample.camera_K = k.astype(np.float32)
    return sample


Result = tuple[Sample | None, list[str], list[str]]  # a sample (None: skipped), its warnings, its notes


def _load(load: Callable[[Any], Loaded], options: ConvertOptions, task: Any) -> Result:
    """Read one task's sample, resampled to --size, its depth holes filled; a SampleError skips it."""
    try:
        loaded = load(task)
    except SampleError as exc:
        return None, [str(exc)], []
    sample = loaded.sample
    if options.size is not None:
        sample = resample(sample, options.size)
    if sample.depth_filled is None:
        sample.depth_filled = fill_depth(sample.depth)
    return sample, loaded.warnings, loaded.notes


def _complete(result: Result, options: ConvertOptions, plan: Plan | None) -> Result:
    """Derive a loaded sample's label maps; with a plan, also compress its image chunks."""
    sample = result[0]
    if sample is not None:
        sample.complete(options.quality_mode)
        if plan is not None:
            sample.chunks = encode_images(sample, plan)
    return result


def _process(load: Callable[[Any], Loaded], options: ConvertOptions, plan: Plan | None, task: Any) -> Result:
    return _complete(_load(load, options, task), options, plan)


def _results(
    load, tasks: Sequence[Any], options: ConvertOptions, conversion: _Conversion
) -> Iterator[Result]:
    """The processed tasks in order; the caller takes each result into `conversion` before the next.

    One process pipelines: a thread reads the samples (and fills their depth holes) ahead, while this one
    draws the label maps, compresses and writes; the two halves take about as long. Otherwise samples are
    processed here until a usable one opens the writer (under "auto" it fixes the compression plan), and the
    rest in worker processes, which also compress.
    """
    workers = options.workers or os.cpu_count() or 1
    if workers <= 1 or len(tasks) <= 1:
        for result in _ahead(partial(_load, load, options), tasks):
            yield _complete(result, options, None)  # the writer compresses
        return
    k = 0
    while k < len(tasks) and conversion.writer is None:
        yield _process(load, options, None, tasks[k])
        k += 1
    if conversion.writer is None:
        return
    ctx = multiprocessing.get_context("forkserver")
    with ctx.Pool(min(workers, len(tasks) - k), initializer=_ignore_sigint) as pool:
        plan = conversion.writer.plan
        yield from pool.imap(partial(_process, load, options, plan), tasks[k:], chunksize=1)


def _ahead(fn: Callable[[Any], Any], tasks: Sequence[Any], depth: int = 2) -> Iterator[Any]:
    """fn over tasks in order, computed in one background thread up to `depth` tasks ahead of the caller.

    Image decoding releases the GIL, so reading the next sample overlaps labelling, compressing and writing
    this one. An exception (Ctrl-C included) comes out where its task's result would have.
    """
    todo = iter(tasks)
    with ThreadPoolExecutor(1, thread_name_prefix="convert-load") as pool:
        running = deque(pool.submit(fn, task) for task in islice(todo, depth))
        try:
            while running:
                result = running.popleft().result()
                running.extend(pool.submit(fn, task) for task in islice(todo, 1))
                yield result
        finally:
            for future in running:
                future.cancel()


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which terminates the pool (a worker killed mid-write hangs it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run(
    tasks: Sequence[Any],
    load: Callable[[Any], Loaded],
    out: str | Path,
    target: Target,
    options: ConvertOptions,
    *,
    desc: str = "convert",
) -> Report:
    """Convert `tasks` in order into `out`; fatal problems raise GraspDataError and leave no output.

    The first usable sample opens the writer (it fixes the image size and, under "auto", the compression
    plan); see `_results` for who does what.
    """
    out = Path(out)
    check_writable(out)
    tasks = list(tasks)[: options.limit] if options.limit is not None else list(tasks)
    conversion = _Conversion(out, target, options)
    try:
        with tqdm(total=len(tasks), desc=desc, unit="sample", disable=not options.progress) as bar:
            for result in _results(load, tasks, options, conversion):
                conversion.take(result)
                bar.update()
        conversion.finish()
    except BaseException:
        conversion.abort()
        raise
    return conversion.report


class _Conversion:
    """The state of one run: the report, and the writer once the first usable sample has come."""

    def __init__(self, out: Path, target: Target, options: ConvertOptions):
        self.out, self.target, self.options = out, target, options
        self.report = Report(out, warnings=list(target.warnings))
        self.writer: GraspWriter | None = None
        self.size = options.size

    def take(self, result: Result) -> None:
        """Log one loaded sample's warnings and notes, and write it unless it was skipped."""
        sample, warnings, notes = result
        self.report.notes.extend(notes)
        if sample is not None and self.size is not None and sample.size != tuple(self.size):
            warnings = [*warnings, f"{sample.source}: image is {sample.size}, expected {tuple(self.size)}"]
            sample = None
        _note(self.report, warnings, self.options.strict)
        if sample is None:
            self.report.skipped += 1
            return
        if self.writer is None:
            self.size = sample.size
            self.writer = _open(self.out, self.size, self.target, self.options)
        self.writer.append(sample)
        self.report.samples += 1
        self.report.grasps += len(sample.grasps)

    def finish(self) -> None:
        if self.writer is None:
            root = self.target.sources[0].get("root") if self.target.sources else None
            why = f" (first problem: {self.report.warnings[0]})" if self.report.warnings else ""
            raise GraspDataError(f"no usable samples found{why}", root)
        for message in [*self.report.warnings, *self.report.notes]:
            self.writer.log(message)
        self.writer.close()

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.abort()


def _note(report: Report, warnings: list[str], strict: bool) -> None:
    if warnings and strict:
        raise GraspDataError(f"{warnings[0]} (--strict)")
    report.warnings.extend(warnings)


def _open(out: Path, size: tuple[int, int], target: Target, options: ConvertOptions) -> GraspWriter:
    return GraspWriter(
        out,
        size,
        depth_kind=target.depth_kind,
        quality_mode=options.quality_mode,
        sources=target.sources,
        instance_mask_method=target.instance_mask_method,
        compression=options.compression,
        attrs=target.attrs,
    )
