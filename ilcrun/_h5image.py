"""Many HDF5 files of one layout, written from a byte image instead of object by object.

A run writes one iteration file after another, and all of them have the same
layout: the same datasets (names, dtypes, shapes, units), groups and attributes;
only the numbers differ. Creating those objects through HDF5 costs about 2 ms per
file (each dataset and attribute is a small transaction of the library), far more
than the numbers themselves take to write. So the first file of a layout is made
by h5py as usual, with a unique bit pattern (a *sentinel*) in place of every
numeric attribute value; its bytes become the layout's *image*: the dataset
storage offsets come from HDF5 (``DatasetID.get_offset``), the attribute value
offsets from finding the sentinels. Every further file of that layout is the
image with the attribute values put in place and the arrays written at their
offsets, in one ``writev`` - a few tens of microseconds plus the data.

What makes this sound:

* only layouts HDF5 stores plainly are imaged: contiguous datasets, attributes in
  version-1 object headers (files created without creation-order tracking, whose
  headers carry no checksum), numeric attribute values of fixed size. Text and
  other attribute values are part of the layout (an iteration's ``outcome`` text
  differs only at the end of a run, which then gets a layout of its own);
* a sentinel must occur exactly once in the image, outside the data regions;
* a large array that repeats an earlier one is stored as a second name of it, and a
  constant one as a fill value with no storage (:meth:`Plan.compact_pattern`), so those
  bytes are not written at all; which arrays do so is part of the layout, the fill
  values are numbers the image carries like attribute values (HDF5 writes a fill value
  twice, in its old and new header messages: every copy is put in place). An array the
  caller knows to be stored in another file (:meth:`Plan.dataset` ``external=``) is an
  external link to it, its target part of the layout;
* an image is checked before it is trusted: it must give back, byte for byte, the
  layout's first file (written by h5py) from that file's plan; for a large layout,
  whose first file is not kept, the first file written from the image is read back
  with h5py and compared with what was asked, value by value. Any difference
  (another HDF5 version laying out files differently, say) retires the image and
  the layout is written by h5py from then on. Every file is a normal HDF5 file
  either way.
"""

from __future__ import annotations

import os
import struct
from collections import OrderedDict

import numpy as np

from ilcrun._arrays import bits, same_bits

_NUMERIC = "iuf"
_F8 = struct.Struct("<d")   # a Python float as an HDF5 little-endian double
#: Arrays of at least this size are stored once when they repeat an earlier array of the
#: file, and without storage when they hold one value (see :meth:`Plan.fill`).
COMPACT_MIN_BYTES = 64 << 10


class Plan:
    """What one file holds: groups, datasets and attributes, in creation order.

    ``datasets``: (path, array); ``attrs``: (object path, name, value) with ``""`` for the
    root group.
    """

    __slots__ = ("groups", "datasets", "attrs", "external", "_pattern")

    def __init__(self):
        self.groups: list[str] = []
        self.datasets: list[tuple[str, np.ndarray]] = []
        self.attrs: list[tuple[str, str, object]] = []
        #: dataset index -> (file name, object path) of the file that stores it
        self.external: dict[int, tuple[str, str]] = {}
        self._pattern = None

    def copy(self) -> "Plan":
        """A plan with copies of the arrays (so later changes to the caller's arrays do not reach it)."""
        p = Plan()
        p.groups = list(self.groups)
        p.datasets = [(path, a.copy()) for path, a in self.datasets]
        p.attrs = list(self.attrs)
        p.external = dict(self.external)
        return p

    def dataset(self, path: str, data, dtype=None, external: tuple[str, str] | None = None):
        """Add dataset ``path``. ``external=(file name, object path)``: the same array is stored
        there, with the same attributes (an earlier file of a run, in the same folder); this
        file holds an external link to it instead of the bytes."""
        if external is not None:
            self.external[len(self.datasets)] = (str(external[0]), str(external[1]))
        self.datasets.append((path, np.ascontiguousarray(data, dtype=dtype)))
        self._pattern = None

    def attr(self, obj: str, name: str, value):
        self.attrs.append((obj, name, value))
        self._pattern = None

    def compact_pattern(self) -> list:
        """How each dataset is stored when written compactly: ``None`` (its own storage),
        ``("link", j)`` (a second name of dataset ``j``: a large array equal to that earlier
        one, with the same attributes), ``"fill"`` (a large array of one value: a fill
        value, no storage) or ``("external", file, path)`` (stored in another file).
        Other arrays below ``COMPACT_MIN_BYTES`` always have their own storage."""
        if self._pattern is None:
            pattern, stored = [], []
            for d, (path, a) in enumerate(self.datasets):
                kind = None
                if d in self.external:
                    pattern.append(("external",) + self.external[d])
                    continue
                if a.nbytes >= COMPACT_MIN_BYTES:
                    same = next((j for j in stored if same_bits(a, self.datasets[j][1])
                                 and self._attrs_of(self.datasets[j][0]) == self._attrs_of(path)), None)
                    if same is not None:
                        kind = ("link", same)
                    elif _constant(a):
                        kind = "fill"
                if kind is None:
                    stored.append(len(pattern))
                pattern.append(kind)
            self._pattern = pattern
        return self._pattern

    def slot_bytes(self, slot) -> bytes:
        """The bytes of a number an image carries: attribute ``k`` (an int) or the fill value of
        dataset ``d`` (``("fill", d)``)."""
        if isinstance(slot, tuple):
            return self.datasets[slot[1]][1].reshape(-1)[:1].tobytes()
        v = self.attrs[slot][2]
        return _F8.pack(v) if type(v) is float else _attr_array(v).tobytes()

    # -- the layout ------------------------------------------------------------------------------
    def numeric_slots(self) -> list[int]:
        """Indices of the attributes whose values an image can carry (plain numbers); those of
        external datasets are not in this file."""
        ext = self._external_paths()
        return [k for k, (obj, _, v) in enumerate(self.attrs) if _attr_array(v) is not None and obj not in ext]

    def _external_paths(self) -> set:
        return {self.datasets[d][0] for d in self.external}

    def layout_key(self):
        """Hashable description of everything but the numbers, or None when no image can be used."""
        ds = []
        for (path, a), kind in zip(self.datasets, self.compact_pattern()):
            if a.dtype.kind not in "iufb" or a.dtype.byteorder == ">":
                return None
            ds.append((path, a.dtype.str, a.shape, kind))
        at = []
        for obj, name, v in self.attrs:
            if type(v) is float:
                at.append((obj, name, "<f8"))
                continue
            arr = _attr_array(v)
            if arr is not None:
                at.append((obj, name, arr.dtype.str))
            elif isinstance(v, (str, bool, np.bool_)):
                at.append((obj, name, type(v).__name__, v))
            else:
                return None
        return (tuple(self.groups), tuple(ds), tuple(at))

    def fill(self, f, values=None, compact=False, deferred: list | None = None):
        """Create everything in the open h5py file ``f``; ``values`` replaces numbers by slot
        (:meth:`slot_bytes`: attribute index, or ``("fill", d)`` for a fill value).

        ``compact`` stores the datasets as :meth:`compact_pattern` says: a large array
        (``COMPACT_MIN_BYTES``) that holds one value throughout as a dataset with that fill
        value and no storage, a large array equal to an earlier one with the same attributes
        as a second name (hard link) of it. Readers see the same data either way.
        ``deferred``: large arrays are left for the caller to write after the file is
        closed (:func:`ilcrun.store._new_dataset`).
        """
        from ilcrun.store import _new_dataset, _set_attr

        values = values or {}
        for g in self.groups:
            f.create_group(g)
        pattern = self.compact_pattern() if compact else [None] * len(self.datasets)
        for d, ((path, a), kind) in enumerate(zip(self.datasets, pattern)):
            if d in self.external:      # always a link: the bytes are in the other file
                f.id.links.create_external(path.encode(), self.external[d][0].encode(),
                                           self.external[d][1].encode())
            elif kind == "fill":
                fv = values.get(("fill", d), a.flat[0])
                f.create_dataset(path, shape=a.shape, dtype=a.dtype, fillvalue=fv, track_times=False)
            elif kind is not None:
                f[path] = f[self.datasets[kind[1]][0]]
            else:
                _new_dataset(f, path, a, deferred)
        ext = self._external_paths()
        for k, (obj, name, v) in enumerate(self.attrs):
            if obj not in ext:          # its attributes are the stored dataset's
                _set_attr(f[obj] if obj else f, name, values.get(k, v))


    def _attrs_of(self, path):
        return [(name, v) for obj, name, v in self.attrs if obj == path]


def _constant(a: np.ndarray) -> bool:
    v = bits(a)
    if v.size < 2 or v[-1] != v[0] or v[v.size // 2] != v[0] or v[1] != v[0]:
        return False        # the usual answer, without a pass over the array
    return bool(np.all(v == v[0]))


def _attr_array(v):
    """The numpy scalar an attribute value is stored as, when it is a plain number."""
    if type(v) is float:                # most of them: the quick answer
        return np.float64(v)
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        return None
    a = np.asarray(v)
    return a if a.dtype.kind in _NUMERIC and a.dtype.byteorder != ">" else None


class Image:
    """The bytes of one layout's file, with where each array and each number goes."""

    def __init__(self, data: bytes, regions: list, slots: list):
        #: [(offset, nbytes, dataset index)] of the arrays, sorted by offset
        self.regions = regions
        #: [(offset, nbytes, slot)] of the numbers (:meth:`Plan.slot_bytes`), sorted by offset
        self.slots = slots
        self.size = len(data)          # the arrays' bytes are not kept: only the gaps between them
        self.checked = False
        # the bytes between the arrays, and which slots fall into which of them
        self.gaps, self.gap_slots = [], []
        start = 0
        bounds = [(o, n) for o, n, _ in regions] + [(len(data), 0)]
        for o, n in bounds:
            self.gaps.append(data[start:o])
            self.gap_slots.append([(so - start, sn, k) for so, sn, k in slots if start <= so < o])
            start = o + n

    def write(self, path, plan: Plan):
        """Write ``plan``'s file (same layout as the image's) to ``path``."""
        vecs = self.vectors(plan)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            _writev_all(fd, [v for v in vecs if len(v)])
        finally:
            os.close(fd)

    def vectors(self, plan: Plan) -> list:
        """The bytes of ``plan``'s file, in pieces: the gaps with the numbers in place, and the arrays."""
        vecs = []
        arrays = plan.datasets
        for g, (gap, gslots) in enumerate(zip(self.gaps, self.gap_slots)):
            if gslots:
                gap = bytearray(gap)
                for off, n, k in gslots:
                    gap[off:off + n] = plan.slot_bytes(k)
            vecs.append(gap)
            if g < len(self.regions):
                _, n, d = self.regions[g]
                vecs.append(memoryview(arrays[d][1]).cast("B"))
        return vecs


def _writev_all(fd, vecs):
    total = sum(len(v) for v in vecs)
    done = 0
    while vecs:
        n = os.writev(fd, vecs[:1024])
        done += n
        if done >= total:
            return
        # a short write: drop what went out and go on from there
        while vecs and n >= len(vecs[0]):
            n -= len(vecs[0])
            vecs = vecs[1:]
        if n:
            vecs = [memoryview(vecs[0])[n:]] + vecs[1:]


def _sentinel(dtype: np.dtype, rng) -> np.ndarray:
    return np.frombuffer(rng.bytes(dtype.itemsize), dtype=dtype)[0]


def build_image(path, plan: Plan) -> Image | None:
    """Write ``plan``'s file to ``path`` with h5py (sentinels in place of the numbers) and
    return the image of its layout; None when the layout cannot be imaged. The file at
    ``path`` is then a scratch file: the caller writes the real one from the image."""
    import h5py

    rng = np.random.default_rng(0x11C)
    pattern = plan.compact_pattern()
    sentinels = {k: _sentinel(_attr_array(plan.attrs[k][2]).dtype, rng) for k in plan.numeric_slots()}
    sentinels.update({("fill", d): _sentinel(a.dtype, rng)
                      for d, ((_, a), kind) in enumerate(zip(plan.datasets, pattern)) if kind == "fill"})
    with h5py.File(path, "w", libver="earliest") as f:
        plan.fill(f, sentinels, compact=True)
        regions = []
        for d, ((p, a), kind) in enumerate(zip(plan.datasets, pattern)):
            if a.nbytes == 0 or kind is not None:
                continue
            off = f[p].id.get_offset()
            if off is None:
                return None
            regions.append((int(off), a.nbytes, d))
    with open(path, "rb") as fh:
        data = fh.read()
    regions.sort()
    ends = [o + n for o, n, _ in regions]
    if any(e > o for e, (o, _, _) in zip(ends, regions[1:])) or (ends and ends[-1] > len(data)):
        return None
    # sentinels are looked for outside the arrays only: in the bytes between them
    gaps, start = [], 0
    for o, n, _ in regions + [(len(data), 0, None)]:
        gaps.append((start, data[start:o]))
        start = o + n
    found = []
    for k, s in sentinels.items():
        b = s.tobytes()
        at = [g0 + i for g0, gap in gaps for i in _find_all(gap, b)]
        # an attribute value is stored once; a fill value in each of its header messages
        if not at or (len(at) > 1 and not isinstance(k, tuple)):
            return None
        found += [(a, len(b), k) for a in at]
    found.sort()
    return Image(bytes(data), regions, found)


def _find_all(data: bytes, b: bytes) -> list:
    out, at = [], data.find(b)
    while at >= 0:
        out.append(at)
        at = data.find(b, at + 1)
    return out


def matches(path, plan: Plan) -> bool:
    """Whether the file at ``path`` holds exactly what ``plan`` asks (read with h5py)."""
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            for p, a in plan.datasets:
                got = f[p][()]
                if got.dtype != a.dtype or got.shape != a.shape or got.tobytes() != a.tobytes():
                    return False
            for obj, name, v in plan.attrs:
                got = (f[obj] if obj else f).attrs[name]
                if isinstance(got, bytes):
                    got = got.decode()
                want = _attr_array(v)
                if want is not None:
                    if np.asarray(got).dtype != want.dtype or np.asarray(got).tobytes() != want.tobytes():
                        return False
                elif got != v:
                    return False
    except (OSError, KeyError, ValueError, TypeError):
        return False
    return True


class ImageWriter:
    """Writes plans through images of their layouts: the first file of a layout by h5py, the
    second makes the image (the third for a large layout), later ones are written from it
    (images of the last few layouts kept).

    An image is checked once before it is trusted. For a small layout the first file is kept
    as a reference: the image must give back its bytes exactly from its plan. A large one's
    first file written from the image is read back with h5py instead (:func:`matches`).

    A large layout is imaged at its third file, not its second: making and checking its image
    passes over its arrays three more times (a scratch file by h5py, reading it, reading back
    the first file from the image), which costs several h5py writes of it (50 ms for an 11 MB
    piezo-stepper iteration on a virtual machine whose page cache grew into new memory) and
    saves about 2 ms per later file. A layout that comes back only once (the stepper's two
    iterations per drive frequency) is then written by h5py both times.
    """

    #: layouts whose arrays take at most this many bytes keep their first file as the reference
    REFERENCE_MAX_BYTES = 256 << 10
    #: how many files of a large layout h5py writes before its image is made from the next
    LARGE_FILES_BEFORE_IMAGE = 2

    def __init__(self, keep: int = 4):
        self._images: OrderedDict = OrderedDict()
        self._keep = keep
        #: layouts found not to image faithfully: always written by h5py
        self._refused: set = set()
        #: layouts written by h5py so far: [files, (plan, file bytes) of the first for a small layout]
        self._seen: OrderedDict = OrderedDict()

    def write(self, path, plan: Plan):
        key = plan.layout_key()
        if key is None or key in self._refused:
            self._write_h5py(path, plan)
            return
        img = self._images.get(key)
        seen = self._seen.get(key) if img is None else None
        if img is None and (seen is None or (seen[1] is None and seen[0] < self.LARGE_FILES_BEFORE_IMAGE)):
            # a layout seen once may never come back (trial lengths that change every iteration):
            # plain h5py costs less than making an image
            self._write_h5py(path, plan)
            if seen is not None:
                seen[0] += 1
                self._seen.move_to_end(key)
                return
            ref = None
            if sum(a.nbytes for _, a in plan.datasets) <= self.REFERENCE_MAX_BYTES:
                with open(path, "rb") as fh:
                    ref = (plan.copy(), fh.read())
            self._seen[key] = [1, ref]
            while len(self._seen) > 4 * self._keep:
                self._seen.popitem(last=False)
            return
        if img is None:
            img = build_image(path, plan)
            if img is None:
                self._refused.add(key)
                self._write_h5py(path, plan)
                return
            ref = self._seen.pop(key)[1]
            if ref is not None:
                # h5py's file of the first plan, rebuilt from the image: the same bytes or no image
                if b"".join(img.vectors(ref[0])) != ref[1]:
                    self._refused.add(key)
                    self._write_h5py(path, plan)
                    return
                img.checked = True
            self._images[key] = img
            while len(self._images) > self._keep:
                self._images.popitem(last=False)
        else:
            self._images.move_to_end(key)
        img.write(path, plan)
        if not img.checked:
            if not matches(path, plan):
                self._images.pop(key, None)
                self._refused.add(key)
                self._write_h5py(path, plan)
                return
            img.checked = True

    @staticmethod
    def _write_h5py(path, plan: Plan):
        import h5py

        from ilcrun.store import write_deferred

        deferred = []       # the large arrays are written after HDF5 is done with the file
        with h5py.File(path, "w", libver="earliest") as f:
            plan.fill(f, compact=True, deferred=deferred)
        write_deferred(path, deferred)
