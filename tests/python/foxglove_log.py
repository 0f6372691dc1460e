"""Reads a hexa MCAP log with the reference MCAP reader (`mcap`, seeking, through the summary)
and decodes every message of its Foxglove-native channels with Foxglove's official schemas
(`foxglove-schemas-protobuf`); prints what it found as JSON on stdout.

Usage: python3 foxglove_log.py LOG.mcap
"""

import json
import sys

from mcap.reader import make_reader
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

OFFICIAL = {
    "foxglove.FrameTransform": FrameTransform,
    "foxglove.PoseInFrame": PoseInFrame,
    "foxglove.SceneUpdate": SceneUpdate,
}


def main(path):
    channels = {}
    entity_ids = set()
    red_spheres = 0
    clearances = []
    frames = set()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        summary_counts = {
            summary.channels[cid].topic: n
            for cid, n in summary.statistics.channel_message_counts.items()
        }
        for schema, channel, message in reader.iter_messages():
            c = channels.setdefault(
                channel.topic,
                {
                    "schema": schema.name if schema else "",
                    "schema_encoding": schema.encoding if schema else "",
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                    "decoded": 0,
                },
            )
            c["count"] += 1
            cls = OFFICIAL.get(c["schema"])
            if cls is not None:
                m = cls()
                m.ParseFromString(message.data)
                c["decoded"] += 1
                if isinstance(m, SceneUpdate):
                    for e in m.entities:
                        entity_ids.add(e.id)
                        frames.add(e.frame_id)
                        if e.id.startswith("obstacle/") and len(e.spheres) == 2:
                            colour = e.spheres[1].color
                            red_spheres += colour.r > 0.8 and colour.g < 0.2
                elif isinstance(m, FrameTransform):
                    frames.add(m.parent_frame_id)
            elif c["schema"] == "hexa.view_metrics":
                v = json.loads(message.data)
                c["decoded"] += 1
                if "clearance_m" in v:
                    clearances.append(v["clearance_m"])
    print(
        json.dumps(
            {
                "channels": channels,
                "summary_counts": summary_counts,
                "entity_ids": sorted(entity_ids),
                "frames": sorted(frames),
                "red_safety_spheres": red_spheres,
                "min_view_clearance_m": min(clearances) if clearances else None,
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1])
