"""A bounds check of classic netCDF headers (CDF-1, CDF-2, CDF-5) before libnetcdf sees
them: a corrupt count in a header makes the C library try to allocate it (seconds to
minutes, or an out-of-memory kill), so every count the header declares must fit in the
bytes that remain in the file. Only the header is walked; nothing is allocated from it."""

from __future__ import annotations

import struct

from ..errors import FieldError

_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}
_ABSENT, _DIM, _VAR, _ATT = 0, 0x0A, 0x0B, 0x0C


class _Reader:
    def __init__(self, data: bytes, where: str, big: bool):
        self.data, self.pos, self.where, self.big = data, 0, where, big

    def fail(self, what):
        raise FieldError(f"{self.where}: corrupt netCDF header ({what} at byte {self.pos})")

    def take(self, n):
        if n < 0 or self.pos + n > len(self.data):
            self.fail(f"{n} bytes declared, {len(self.data) - self.pos} left")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def int32(self):
        return struct.unpack(">i", self.take(4))[0]

    def count(self):
        return struct.unpack(">q", self.take(8))[0] if self.big else self.int32()

    def name(self):
        n = self.count()
        self.take(n + (-n) % 4)

    def listing(self, expected_tag, what, min_bytes_each):
        """The length of a dimension, attribute or variable list (0 when absent)."""
        tag, n = self.int32(), self.count()
        if tag == _ABSENT and n == 0:
            return 0
        if tag != expected_tag:
            self.fail(f"bad {what}-list tag")
        return self._bounded(n, min_bytes_each)

    def attrs(self):
        for _ in range(self.listing(_ATT, "attribute", 12)):
            self.name()
            typ = self.int32()
            if typ not in _SIZES:
                self.fail(f"unknown type {typ}")
            m = self.count()
            size = m * _SIZES[typ]
            self.take(size + (-size) % 4)

    def _bounded(self, n, min_bytes_each):
        if n < 0 or n * min_bytes_each > len(self.data) - self.pos:
            self.fail(f"a list of {n} entries")
        return n


def check_classic_header(data: bytes, where: str) -> None:
    """Raise FieldError if a classic netCDF header declares more than the file holds."""
    if len(data) < 8 or data[:3] != b"CDF":
        return
    version = data[3]
    if version not in (1, 2, 5):
        raise FieldError(f"{where}: unknown netCDF classic version {version}")
    r = _Reader(data, where, big=version == 5)
    r.take(4)
    r.count()  # number of records
    for _ in range(r.listing(_DIM, "dimension", 8)):
        r.name()
        r.count()
    r.attrs()
    for _ in range(r.listing(_VAR, "variable", 16)):
        r.name()
        ndims = r.count()
        for _ in range(r._bounded(ndims, 4)):
            r.count()
        r.attrs()
        r.int32()
        r.count() if version == 5 else r.int32()   # vsize
        r.take(4 if version == 1 else 8)           # begin
