"""Join unified files (e.g. shards of one capture) into one, streaming sample by sample.

The inputs must agree on image size, depth kind and quality mode, and their sample ids must be unique.
Logs are concatenated; extra per-sample fields and extra root attributes are kept where every input has
them (equal, for attributes); splits are dropped (indices change), which /log notes. Lazy inputs
(`expand --lazy`) are read through their renderer and written out in full: the output is a plain file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from graspdata.errors import GraspDataError
from graspdata.format import CORE_ATTRS, SAMPLE_FIELDS, GraspFile, GraspWriter, mask_method
from graspdata.info import NOTE_PREFIX
from graspdata.output import check_writable

MUST_MATCH = ("image_size", "depth_kind", "quality_mode")
STORAGE_ATTRS = {"lazy"}  # how an input stores its samples; the output stores every sample in full


def merge(
    inputs: Sequence[str | Path], out: str | Path, *, compression: str = "auto", progress: bool = True
) -> int:
    """Write the samples of `inputs`, in order, into `out`; returns the number of samples."""
    if len(inputs) < 1:
        raise GraspDataError("nothing to merge")
    out = Path(out)
    check_writable(out)
    files = [GraspFile(p) for p in inputs]
    try:
        _check_compatible(files)
        _check_ids(files)
        return _write(files, out, compression, progress)
    finally:
        for f in files:
            f.close()


def _check_compatible(files: list[GraspFile]) -> None:
    first = files[0]
    for f in files[1:]:
        for key in MUST_MATCH:
            if f.attrs.get(key) != first.attrs.get(key):
                raise GraspDataError(
                    f"{key} is {f.attrs.get(key)}, but {first.path} has {first.attrs.get(key)}; "
                    f"files to merge must agree on {', '.join(MUST_MATCH)}",
                    f.path,
                )


def _check_ids(files: list[GraspFile]) -> None:
    seen: dict[str, Path] = {}
    for f in files:
        for sample_id in f.ids:
            if sample_id in seen:
                raise GraspDataError(
                    f"sample id {sample_id!r} is also in {seen[sample_id]}; ids must be unique", f.path
                )
            seen[sample_id] = f.path


def _common_extras(files: list[GraspFile]) -> list[str]:
    names = [set(f.h5["samples"].keys()) - set(SAMPLE_FIELDS) for f in files]
    return sorted(set.intersection(*names))


def _common_attrs(files: list[GraspFile]) -> dict:
    first = files[0].h5.attrs
    keys = set(first.keys()) - CORE_ATTRS - STORAGE_ATTRS
    return {
        k: first[k]
        for k in sorted(keys)
        if all(k in f.h5.attrs and _same(f.h5.attrs[k], first[k]) for f in files)
    }


def _same(a, b) -> bool:
    try:
        return bool((a == b).all()) if hasattr(a == b, "all") else bool(a == b)
    except ValueError:
        return False


def _notes(files: list[GraspFile], extras: list[str], attrs: dict) -> list[str]:
    sizes = ", ".join(f"{f.path} ({len(f)} samples)" for f in files)
    notes = [f"{NOTE_PREFIX}merged from {sizes}"]
    dropped = sorted({name for f in files for name in f.splits()})
    if dropped:
        notes.append(f"{NOTE_PREFIX}splits dropped by merge (sample indices changed): {', '.join(dropped)}")
    every = {k for f in files for k in set(f.h5["samples"].keys()) - set(SAMPLE_FIELDS)}
    if every - set(extras):
        notes.append(
            f"per-sample fields not in every input dropped: {', '.join(sorted(every - set(extras)))}"
        )
    lost = {k for f in files for k in set(f.h5.attrs.keys()) - CORE_ATTRS - STORAGE_ATTRS} - set(attrs)
    if lost:
        notes.append(f"root attributes that differ between inputs dropped: {', '.join(sorted(lost))}")
    lazy = [str(f.path) for f in files if f.lazy is not None]
    if lazy:
        notes.append(f"{NOTE_PREFIX}lazy inputs written out in full: {', '.join(lazy)}")
    return notes


def _write(files: list[GraspFile], out: Path, compression: str, progress: bool) -> int:
    first = files[0]
    methods = {mask_method(f) for f in files}
    extras, attrs = _common_extras(files), _common_attrs(files)
    writer = GraspWriter(
        out,
        first.image_size,
        depth_kind=first.attrs["depth_kind"],
        quality_mode=first.attrs["quality_mode"],
        sources=[s for f in files for s in f.attrs["sources"]],
        instance_mask_method=methods.pop() if len(methods) == 1 else "mixed",
        compression=compression,
        attrs=attrs,
    )
    with writer:
        total = sum(len(f) for f in files)
        with tqdm(total=total, desc="merge", unit="sample", disable=not progress) as bar:
            for f in files:
                for i in range(len(f)):
                    sample = f.sample(i)
                    sample.extra = {k: v for k, v in sample.extra.items() if k in extras}
                    writer.append(sample)
                    bar.update()
        for f in files:
            for line in f.log():
                writer.log(line)
        for line in _notes(files, extras, attrs):
            writer.log(line)
    return total
