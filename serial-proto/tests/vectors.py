#!/usr/bin/env python3
"""The test vectors of docs/serial-protocol.md §8, computed without the Rust code:
struct for the little-endian layouts, zlib.crc32 for the CRC, and COBS as the paper
describes it. Prints the §8 table's rows (compare them with the document; the Rust test
serial-proto/tests/vectors.rs checks the document against the codec).

    python3 serial-proto/tests/vectors.py
"""
import struct
import zlib


def cobs(data):
    """Each block: a code byte n, then n - 1 non-zero bytes (a zero follows unless n is
    255 or the block is the last)."""
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out += block
                block = bytearray()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def version(major, minor):
    return major | minor << 8


def hexs(b):
    return " ".join("%02X" % x for x in b)


INFO = "<BHIIH3IHH"
INFO_ARGS = (0x12345678, 42, 0x0103, 1 << 20, 1 << 20, 1 << 20, 1000, 50)
SENSOR = "<BHH3iBHI"
ROWS = [
    ("Hello{version 1.1, nonce 0x12345678}",
     struct.pack("<BHI", 0x01, version(1, 1), 0x12345678)),
    ("Info{version 1.1, nonce 0x12345678, id 42, firmware 0x0103, "
     "counts_per_rev 1048576 ×3, 1000 Hz, watchdog 50 ms}",
     struct.pack(INFO, 0x81, version(1, 1), *INFO_ARGS)),
    ("Info of a version 1.0 device (otherwise the same)",
     struct.pack(INFO, 0x81, version(1, 0), *INFO_ARGS)),
    ("Torque{seq 0, tau 0 0 0, flags 0}",
     struct.pack("<BH3hB", 0x02, 0, 0, 0, 0, 0)),
    ("Torque{seq 7, tau 1000 −2500 0, ENABLE}",
     struct.pack("<BH3hB", 0x02, 7, 1000, -2500, 0, 1)),
    ("Sensor{seq 7, ack 7, counts 0 524288 −1, status ENABLED, rx_errors 3, "
     "t_us 1000000}",
     struct.pack(SENSOR, 0x82, 7, 7, 0, 524288, -1, 0x08, 3, 1000000)),
    ("Sensor{seq 8, ack 8, counts 1 524287 −1, status ENABLED, rx_errors 3, "
     "t_us 4294967295}",
     struct.pack(SENSOR, 0x82, 8, 8, 1, 524287, -1, 0x08, 3, 0xFFFFFFFF)),
]

for name, payload in ROWS:
    crc = struct.pack("<I", zlib.crc32(payload) & 0xFFFFFFFF)
    wire = cobs(payload + crc) + b"\x00"
    print("| %s | `%s` | `%s` | `%s` |" % (name, hexs(payload), hexs(crc), hexs(wire)))
