#!/usr/bin/env python3
"""Count the messages the python `mcap` package reads from each MCAP file given (the reference
recovery is compared with). For each file, with and without CRC checks: the most of the indexed
reader (make_reader(...).iter_messages()) and the linear StreamReader, each counted up to its
first exception. Argument 1 is how many messages the intact file holds: a reader that gets them
all needs no other try. Prints one JSON object: {path: {"crc": n, "no_crc": n}}."""
import json
import sys

from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader


def indexed(path, validate):
    n = 0
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=validate)
            for _ in reader.iter_messages(log_time_order=False):
                n += 1
    except Exception:
        pass
    return n


def linear(path, validate):
    n = 0
    try:
        with open(path, "rb") as f:
            for record in StreamReader(f, validate_crcs=validate).records:
                if isinstance(record, Message):
                    n += 1
    except Exception:
        pass
    return n


def best(path, validate, total):
    n = indexed(path, validate)
    return n if n == total else max(n, linear(path, validate))


total = int(sys.argv[1])
counts = {}
for path in sys.argv[2:]:
    crc = best(path, True, total)
    counts[path] = {"crc": crc, "no_crc": crc if crc == total else best(path, False, total)}
json.dump(counts, sys.stdout)
