"""`expand(src, out, options)`: stream a unified file through a rotation scheme into a new unified file."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType

import numpy as np
from tqdm import tqdm

from graspdata.errors import GraspDataError
from graspdata.expand import scene, ynet
from graspdata.expand.base import Base, materialise, rotations, skeleton
from graspdata.expand.lazy import LazyStore
from graspdata.expand.options import ExpandOptions
from graspdata.format import GraspFile, GraspWriter, mask_method
from graspdata.lazyfile import FIELDS as LAZY_FIELDS
from graspdata.lazyfile import lazy_attr
from graspdata.output import Report, check_writable
from graspdata.render import WARPED_FIELDS
from graspdata.sample import Sample

SCHEMES: dict[str, ModuleType] = {scene.NAME: scene, ynet.NAME: ynet}
BATCH_BYTES = 32 << 20  # materialised samples held before one batched write
BATCH_SAMPLES = 256


def expand(src: str | Path, out: str | Path, options: ExpandOptions) -> Report:
    """Expand `src` into `out`; fatal problems raise GraspDataError and leave no output."""
    scheme = _scheme(options)
    src, out = Path(src), Path(out)
    check_writable(out)
    if out.exists() and src.exists() and out.resolve() == src.resolve():
        raise GraspDataError("the output would overwrite the input", out)
    with GraspFile(src) as f:
        n = len(f) if options.limit is None else min(len(f), options.limit)
        if n == 0:
            raise GraspDataError("the file holds no samples", src)
        size = scheme.output_size(f.image_size, options)
        writer = _open_writer(f, out, size, options)
        try:
            report = _stream(f, n, scheme, writer, size, options)
            writer.close()
        except BaseException:
            writer.abort()
            raise
    return report


def _scheme(options: ExpandOptions) -> ModuleType:
    if options.scheme not in SCHEMES:
        raise GraspDataError(f"unknown scheme {options.scheme!r} (choose from {', '.join(SCHEMES)})")
    scheme = SCHEMES[options.scheme]
    defaults = ExpandOptions(options.scheme)
    for other in SCHEMES.values():
        for name in set(other.OPTIONS) - set(scheme.OPTIONS):
            if getattr(options, name) != getattr(defaults, name):
                flag = "--" + name.replace("_", "-")
                raise GraspDataError(f"{flag} applies to --scheme {other.NAME} only")
    if options.step is not None and not 0 < options.step <= scheme.SPAN:
        raise GraspDataError(f"--step must be in (0, {scheme.SPAN:g}] degrees")
    for name in ("center_crop", "crop_size"):
        if getattr(options, name) is not None and getattr(options, name) < 1:
            raise GraspDataError(f"--{name.replace('_', '-')} must be at least 1 pixel")
    if options.size is not None and min(options.size) < 1:
        raise GraspDataError("--size must be at least 1 x 1")
    if not options.crop_margin > 0:
        raise GraspDataError("--crop-margin must be positive")
    return scheme


def _open_writer(f: GraspFile, out: Path, size: tuple[int, int], options: ExpandOptions) -> GraspWriter:
    step = options.step or SCHEMES[options.scheme].STEP
    expansion = {
        **options.parameters(),
        "step": step,
        "quality_mode": options.quality_mode or f.attrs["quality_mode"],
        "rotations": len(rotations(step, SCHEMES[options.scheme].SPAN)),
        "source_file": str(f.path),
        "source_samples": len(f),
    }
    attrs = {"expansion": json.dumps(expansion)}
    if options.lazy:
        attrs["lazy"] = lazy_attr(_base_size(f, size, options))
    return GraspWriter(
        out,
        size,
        depth_kind=f.attrs["depth_kind"],
        quality_mode=options.quality_mode or f.attrs["quality_mode"],
        sources=f.attrs["sources"],
        instance_mask_method=mask_method(f),
        compression=options.compression,
        attrs=attrs,
        omit=LAZY_FIELDS if options.lazy else (),
    )


def _base_size(f: GraspFile, size: tuple[int, int], options: ExpandOptions) -> tuple[int, int]:
    return size if options.scheme == scene.NAME else f.image_size


def _stream(
    f: GraspFile,
    n: int,
    scheme: ModuleType,
    writer: GraspWriter,
    size: tuple[int, int],
    options: ExpandOptions,
) -> Report:
    sink = _LazySink(writer, size, mask_method(f)) if options.lazy else _Sink(writer, size)
    report = Report(writer.path)
    source_of: list[np.ndarray] = []
    bar = tqdm(
        total=scheme.count(f, n, options), desc=scheme.NAME, unit="sample", disable=not options.progress
    )
    for i in range(n):
        base, warnings = scheme.base_of(f.sample(i), i, options, size)
        dropped = sink.add(base)
        warnings += _dropped_note(base, dropped)
        for message in warnings:
            writer.log(message)
        report.warnings += warnings
        report.samples += len(base.outputs)
        source_of.append(np.full(len(base.outputs), i, np.int64))
        bar.update(len(base.outputs))
    sink.flush()
    bar.close()
    report.grasps = writer.m
    for line in f.log():
        writer.log(f"(source) {line}")
    _carry_splits(f, writer, np.concatenate(source_of))
    return report


class _Sink:
    """Materialised outputs, written in batches of bounded size."""

    def __init__(self, writer: GraspWriter, size: tuple[int, int]):
        self.writer = writer
        self.size = size
        self.mode = writer.h5.attrs["quality_mode"]
        self.pending: list[Sample] = []
        self.bytes = 0

    def add(self, base: Base) -> list[int]:
        dropped = []
        for out in base.outputs:
            sample, lost = materialise(base, out, self.size, self.mode)
            dropped.append(lost)
            self.pending.append(sample)
            self.bytes += sum(getattr(sample, name).nbytes for name in WARPED_FIELDS)
            if self.bytes >= BATCH_BYTES or len(self.pending) >= BATCH_SAMPLES:
                self.flush()
        return dropped

    def flush(self) -> None:
        self.writer.extend(self.pending)
        self.pending, self.bytes = [], 0


class _LazySink:
    """Lazy outputs: the base image once, then each output's grasps, extras, base index and map."""

    def __init__(self, writer: GraspWriter, size: tuple[int, int], mask_method: str):
        self.writer = writer
        self.size = size
        self.store: LazyStore | None = None
        self.mask_method = mask_method

    def add(self, base: Base) -> list[int]:
        if self.store is None:
            self.store = LazyStore(self.writer, base.size, self.mask_method)
        b = self.store.add_base(base.images, base.to_base)
        dropped = []
        for start in range(0, len(base.outputs), BATCH_SAMPLES):
            outputs = base.outputs[start : start + BATCH_SAMPLES]
            made = [skeleton(base, out, self.size) for out in outputs]
            self.writer.extend([sample for sample, _ in made])
            self.store.add_outputs(b, [out.matrix for out in outputs])
            dropped += [lost for _, lost in made]
        return dropped

    def flush(self) -> None:
        """Nothing is held back."""


def _dropped_note(base: Base, dropped: list[int]) -> list[str]:
    total = sum(dropped)
    if not total:
        return []
    hit = sum(1 for d in dropped if d)
    return [
        f"{base.source.id}: dropped {total} grasps that left the frame, in {hit} of {len(dropped)} rotations"
    ]


def _carry_splits(f: GraspFile, writer: GraspWriter, source_of: np.ndarray) -> None:
    """Each source split, mapped to the output samples made from its samples."""
    for name, parts in f.splits().items():
        mapped = {part: np.flatnonzero(np.isin(source_of, index)) for part, index in parts.items()}
        attrs = dict(f.h5["splits"][name].attrs)
        writer.add_split(name, mapped, attrs)
