"""Draws the 3-D scene of a hexa log as Foxglove would show it at one moment, from the log's
`foxglove.SceneUpdate` messages alone (decoded with Foxglove's official schemas): a top view
(x east, y north) and a side view (x, z) of every entity in force at that time.

Usage:
    python3 deploy/foxglove/render_scene.py LOG.mcap --at SECONDS --out scene.png [--vehicle hexa1]

Needs `pip install mcap foxglove-schemas-protobuf matplotlib`. SECONDS counts from the log's
first message.
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate  # noqa: E402


def entities_at(path, topic, at_s):
    """The entities in force `at_s` seconds into the log (replaced by id, deleted on request)."""
    entities = {}
    start = None
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            start = message.log_time if start is None else start
            if (message.log_time - start) * 1e-9 > at_s:
                break
            if channel.topic != topic:
                continue
            update = SceneUpdate()
            update.ParseFromString(message.data)
            for d in update.deletions:
                if d.type == d.ALL:
                    entities.clear()
                else:
                    entities.pop(d.id, None)
            for e in update.entities:
                entities[e.id] = e
    return entities


def rgba(c):
    return (c.r, c.g, c.b, c.a)


def draw(ax, entities, horizontal, vertical):
    axis = {"x": 0, "y": 1, "z": 2}
    h, v = axis[horizontal], axis[vertical]

    def coords(p):
        xyz = (p.x, p.y, p.z)
        return xyz[h], xyz[v]

    for e in entities.values():
        for line in e.lines:
            pts = [coords(p) for p in line.points]
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], color=rgba(line.color),
                        linewidth=2.2 if e.id == "plan" else 1.2, label=e.id, zorder=3)
        for s in e.spheres:
            c = coords(s.pose.position)
            ax.add_patch(Circle(c, s.size.x / 2, facecolor=rgba(s.color),
                                edgecolor=(0.3, 0.3, 0.3, 0.6), zorder=2))
        for t in e.texts:
            ax.annotate(t.text, coords(t.pose.position), fontsize=8, ha="center", zorder=5)
        for cube in e.cubes:
            c = coords(cube.pose.position)
            ax.plot([c[0]], [c[1]], marker="s", markersize=7, color="k", zorder=6)
        for a in e.arrows:
            c = coords(a.pose.position)
            q = a.pose.orientation
            import math

            yaw = 2 * math.atan2(q.z, q.w)
            if (horizontal, vertical) == ("x", "y"):
                ax.arrow(c[0], c[1], 0.5 * math.cos(yaw), 0.5 * math.sin(yaw), width=0.04,
                         color=rgba(a.color), zorder=7)
    ax.set_xlabel(f"{horizontal} [m]")
    ax.set_ylabel(f"{vertical} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--at", type=float, required=True, help="seconds from the log's start")
    ap.add_argument("--out", required=True, help="the PNG to write")
    ap.add_argument("--vehicle", default="hexa1")
    a = ap.parse_args()
    entities = entities_at(a.log, f"/hexa/{a.vehicle}/foxglove/scene", a.at)
    if not entities:
        raise SystemExit(f"{a.log}: no scene entities by {a.at} s")
    fig, (top, side) = plt.subplots(1, 2, figsize=(13, 6))
    draw(top, entities, "x", "y")
    top.set_title(f"top view at {a.at:.1f} s")
    draw(side, entities, "x", "z")
    side.set_title("side view")
    handles, labels = top.get_legend_handles_labels()
    top.legend(dict(zip(labels, handles)).values(), dict(zip(labels, handles)).keys(),
               loc="upper right", fontsize=8)
    fig.suptitle(f"{a.log}: the scene from its foxglove.SceneUpdate messages")
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"{a.out}: {len(entities)} entities: {', '.join(sorted(entities))}")


if __name__ == "__main__":
    main()
