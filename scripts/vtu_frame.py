#!/usr/bin/env python3
"""Reads the binary VTK frames that `alesph run` writes (OUT/frames/*.vtu): a helper for the
frame scripts. `read(path)` returns {array name: list of values}, a vector array as tuples.
Standard library only."""
import base64
import re
import struct

_ARRAY = re.compile(
    r'<DataArray type="(\w+)" Name="(\w+)" NumberOfComponents="(\d+)" format="binary">'
    r"\s*([A-Za-z0-9+/=]+)")
_FORMAT = {"Float64": "d", "Int64": "q", "UInt8": "B"}


def read(path):
    """Every data array of the frame; each block is a UInt64 byte count, then the values."""
    out = {}
    for m in _ARRAY.finditer(open(path).read()):
        kind, name, comps, data = m.group(1), m.group(2), int(m.group(3)), m.group(4)
        raw = base64.b64decode(data)
        nbytes = struct.unpack("<Q", raw[:8])[0]
        code = _FORMAT[kind]
        vals = struct.unpack("<%d%s" % (nbytes // struct.calcsize(code), code), raw[8:8 + nbytes])
        if comps > 1:
            vals = [tuple(vals[i * comps:(i + 1) * comps]) for i in range(len(vals) // comps)]
        out[name] = list(vals)
    return out
