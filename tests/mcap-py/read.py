"""Reads a precess run log with python's `mcap` package, both ways a tool would: the seeking
reader (summary, chunk and message indexes, log-time order) and the streaming reader (every
record in file order, chunk CRCs checked). Prints one JSON object: per topic the message
count, the schema name and encoding, and the first and last message decoded; the summary's
statistics; the metadata names and attachment names; a SHA-256 over every message's topic,
log time and bytes in log-time order."""
import hashlib
import json
import sys

from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader


def main(path):
    topics = {}
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            t = topics.setdefault(
                channel.topic,
                {"count": 0, "schema": schema.name, "schema_encoding": schema.encoding,
                 "message_encoding": channel.message_encoding, "first": None, "last": None},
            )
            t["count"] += 1
            doc = json.loads(message.data)
            if t["first"] is None:
                t["first"] = doc
            t["last"] = doc
            digest.update(channel.topic.encode())
            digest.update(message.log_time.to_bytes(8, "little"))
            digest.update(message.data)
        metadata = [m.name for m in reader.iter_metadata()]
        attachments = [a.name for a in reader.iter_attachments()]
    streamed = 0
    with open(path, "rb") as f:
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Message):
                streamed += 1
    stats = summary.statistics
    print(json.dumps({
        "topics": topics,
        "message_count": stats.message_count,
        "chunk_count": stats.chunk_count,
        "streamed_messages": streamed,
        "metadata": metadata,
        "attachments": attachments,
        "sha256": digest.hexdigest(),
    }))


if __name__ == "__main__":
    main(sys.argv[1])
