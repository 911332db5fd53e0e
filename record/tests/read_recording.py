#!/usr/bin/env python3
"""The independent reader of a palanquin recording: the PyPI `mcap` package (not our crate).

Usage: read_recording.py RECORDING EXPECTED_JSON

EXPECTED_JSON says what the writer wrote: {"profile", "metadata": {key: value},
"channels": {topic: {"schema_name", "schema_encoding", "message_encoding", "count",
"first_log_time", "last_log_time", "crc32"}}}, where crc32 is the CRC-32 (zlib's) of the
channel's message payloads concatenated in write order. This script reads the file with mcap's reader,
checks the header's profile, the palanquin metadata, every channel's schema and counts, that
every JSON-schema channel's schema is a valid JSON schema and every one of its messages
validates against it, and prints one line per channel. Exit 0 when everything matches,
1 (with the differences on stderr) otherwise.
"""

import json
import sys
import zlib

from mcap.reader import make_reader
import jsonschema


def main() -> int:
    path, expected_path = sys.argv[1], sys.argv[2]
    with open(expected_path) as f:
        expected = json.load(f)
    problems = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        if header.profile != expected["profile"]:
            problems.append(f"profile {header.profile!r}, expected {expected['profile']!r}")
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        if metadata.get("palanquin") != expected["metadata"]:
            problems.append(f"metadata {metadata.get('palanquin')}, expected {expected['metadata']}")

        seen = {}
        validators = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema is None:
                problems.append(f"{channel.topic}: no schema")
                continue
            s = seen.setdefault(
                channel.topic,
                {
                    "schema_name": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                    "first_log_time": message.log_time,
                    "last_log_time": message.log_time,
                    "crc32": 0,
                },
            )
            s["count"] += 1
            s["first_log_time"] = min(s["first_log_time"], message.log_time)
            s["last_log_time"] = max(s["last_log_time"], message.log_time)
            s["crc32"] = zlib.crc32(message.data, s["crc32"])
            if schema.encoding == "jsonschema":
                if schema.id not in validators:
                    doc = json.loads(schema.data)
                    jsonschema.Draft202012Validator.check_schema(doc)
                    validators[schema.id] = jsonschema.Draft202012Validator(doc)
                errors = list(validators[schema.id].iter_errors(json.loads(message.data)))
                if errors:
                    problems.append(
                        f"{channel.topic} message {message.sequence}: {errors[0].message}"
                    )

        for topic, want in expected["channels"].items():
            got = seen.get(topic)
            if got is None:
                problems.append(f"{topic}: missing")
                continue
            for key, value in want.items():
                if got[key] != value:
                    problems.append(f"{topic}: {key} {got[key]!r}, expected {value!r}")
            print(
                f"{topic} {got['schema_name']} ({got['schema_encoding']}) "
                f"{got['message_encoding']} {got['count']}"
            )
        for topic in seen.keys() - expected["channels"].keys():
            problems.append(f"{topic}: not written by the test")

    for p in problems[:20]:
        print(p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
