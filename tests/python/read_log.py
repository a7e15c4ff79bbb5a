#!/usr/bin/env python3
"""Read a shearcell MCAP log with the python `mcap` package (the reference reader Foxglove's
tooling shares) and print, as JSON: per topic the schema name and encodings and every message
decoded, and every metadata record. The Rust test compares this with what it wrote."""
import json
import sys

from mcap.reader import make_reader

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    topics = {}
    for schema, channel, message in reader.iter_messages():
        t = topics.setdefault(channel.topic, {
            "schema_name": schema.name,
            "schema_encoding": schema.encoding,
            "schema": json.loads(schema.data),
            "message_encoding": channel.message_encoding,
            "log_time_ns": [],
            "messages": [],
        })
        t["log_time_ns"].append(message.log_time)
        t["messages"].append(json.loads(message.data))
    metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
json.dump({"topics": topics, "metadata": metadata}, sys.stdout)
