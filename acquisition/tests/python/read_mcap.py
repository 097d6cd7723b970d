"""Reads an underfoot take's MCAP raw log with the official Python MCAP
library (pip install mcap zstandard lz4), without our code, and prints what
it found as JSON: the profile, the summary's message count, and per topic the
message encoding, schema name and encoding, the number of messages, the
SHA-256 of their data concatenated in log order, and the log and publish
times of the first message. JSON samples are parsed and their schema's
required keys checked."""

import hashlib
import json
import sys

from mcap.reader import make_reader


def main(path):
    out = {"topics": {}}
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        out["profile"] = header.profile
        summary = reader.get_summary()
        out["message_count"] = summary.statistics.message_count if summary and summary.statistics else None
        hashes = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = out["topics"].setdefault(
                channel.topic,
                {
                    "message_encoding": channel.message_encoding,
                    "schema": schema.name if schema else None,
                    "schema_encoding": schema.encoding if schema else None,
                    "messages": 0,
                    "first_log_time": message.log_time,
                    "first_publish_time": message.publish_time,
                    "metadata": dict(channel.metadata),
                },
            )
            t["messages"] += 1
            hashes.setdefault(channel.topic, hashlib.sha256()).update(message.data)
            if channel.message_encoding == "json":
                sample = json.loads(message.data)
                required = json.loads(schema.data).get("required", [])
                missing = [k for k in required if k not in sample]
                if missing:
                    raise SystemExit(f"{channel.topic}: sample without {missing}")
        for topic, h in hashes.items():
            out["topics"][topic]["sha256"] = h.hexdigest()
        out["metadata"] = {}
        for m in reader.iter_metadata():
            out["metadata"][m.name] = dict(m.metadata)
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
