#!/usr/bin/env python3
"""Reads an MCAP file with Foxglove's own Python reader (the `mcap` package, not ravs's code)
and prints what a test compares with ravs's reading of it, as JSON: the summary's counts, each
topic's schema and encodings, the chunks' compression, message counts and whether log times
only rise, every command, and each image's size and the CRC-32 of its decoded pixels, by
sequence."""
import base64
import json
import sys
import zlib

from mcap.reader import make_reader


def main(path):
    topics = {}
    images = {}
    commands = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = topics.setdefault(
                channel.topic,
                {
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                    "rising": True,
                    "last": 0,
                },
            )
            t["count"] += 1
            t["rising"] = t["rising"] and message.log_time >= t["last"]
            t["last"] = message.log_time
            body = json.loads(message.data)
            if schema.name == "foxglove.RawImage":
                pixels = base64.b64decode(body["data"])
                assert len(pixels) == body["step"] * body["height"], "an image's data is step x height"
                stamp = body["timestamp"]["sec"] * 1_000_000_000 + body["timestamp"]["nsec"]
                assert stamp == message.log_time, "an image is logged at its capture time"
                images[str(body["sequence"])] = {
                    "width": body["width"],
                    "height": body["height"],
                    "encoding": body["encoding"],
                    "crc32": zlib.crc32(pixels),
                }
            elif channel.topic == "/control/commands":
                commands.append(body["command"])
    for t in topics.values():
        del t["last"]
    stats = summary.statistics
    print(
        json.dumps(
            {
                "message_count": stats.message_count,
                "channel_message_counts": {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()},
                "topics": topics,
                "commands": commands,
                "chunk_compression": sorted({c.compression for c in summary.chunk_indexes}),
                "images": images,
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1])
