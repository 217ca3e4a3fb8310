#!/usr/bin/env python3
"""Prints the state samples of an MCAP file written by arm-logger, one JSON object per line.

Reads any encoding and compression the logger writes with the MCAP project's own Python
packages, nothing of armd's: `mcap` (the reader; zstd and lz4 chunks), and for the compact
`cdr` encoding `mcap-ros2-support`, which decodes ROS 2 CDR from the `ros2msg` schema the
file carries. A `json` message is printed as it is; a `cdr` message as the same fields.

    pip install -r clients/python/requirements.txt
    python3 clients/python/read_log.py /var/lib/armd/log/arm-20250101T120000Z-001-001.mcap

Exits 1 for a file that cannot be read, printing why.
"""

import argparse
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

TOPIC = "/arm/state"


def as_plain(value):
    """A decoded ROS 2 message (nested SimpleNamespace, lists) as plain dicts and lists."""
    if hasattr(value, "__slots__") or hasattr(value, "__dict__"):
        fields = getattr(value, "__slots__", None) or vars(value).keys()
        return {name: as_plain(getattr(value, name)) for name in fields}
    if isinstance(value, (list, tuple)):
        return [as_plain(v) for v in value]
    return value


def samples(stream):
    """(schema encoding, sample dict) for each message on the state topic."""
    ros2 = Ros2DecoderFactory()
    decoders = {}
    reader = make_reader(stream)
    # Linear read: a killed logger's file has no summary, and order is the file's.
    for schema, channel, message in reader.iter_messages(topics=[TOPIC], log_time_order=False):
        if channel.message_encoding == "json":
            yield json.loads(message.data)
        elif channel.message_encoding == "cdr":
            if schema.id not in decoders:
                decoders[schema.id] = ros2.decoder_for(channel.message_encoding, schema)
            yield as_plain(decoders[schema.id](message.data))
        else:
            raise ValueError(f"unknown message encoding {channel.message_encoding!r}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file", help="an MCAP file written by arm-logger")
    args = parser.parse_args()
    try:
        with open(args.file, "rb") as stream:
            for sample in samples(stream):
                print(json.dumps(sample, allow_nan=True))
    # The mcap package raises its own error types besides OSError and ValueError.
    except Exception as e:  # noqa: BLE001
        print(f"read_log.py: {args.file}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
