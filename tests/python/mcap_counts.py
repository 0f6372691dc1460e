"""Reads an MCAP file with the reference Python reader's default entry point (`make_reader` on
a seekable file, as every user would) and prints its messages per channel as JSON, with
whether the file had a summary.

Usage: python3 mcap_counts.py LOG.mcap
"""

import json
import sys

from mcap.reader import make_reader


def main(path):
    counts = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for _schema, channel, _message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    print(json.dumps({"counts": counts, "summary": summary is not None}))


if __name__ == "__main__":
    main(sys.argv[1])
