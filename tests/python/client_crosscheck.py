"""The Python client's half of the differential test in `tests/python_client.rs`.

    python3 client_crosscheck.py IN.json OUT.json

IN (written by the Rust test with `hexa_msgs::encode`):

    {"schema_version": 5, "tags": {"state": 1, …},
     "vectors": [{"name", "type", "hex", "fields"}],    # Rust-encoded messages, serde JSON
     "payloads": [{"type", "hex"}]}                      # corrupted and hand-made payloads

OUT:

    {"schema_version", "tags",                       # the Python side's
     "vectors": [{"name", "fields_match", "decoded", "reencoded", "from_fields"}],
     "payloads": [{"kind", "reencoded"}],            # "ok" or the refusal, for each payload
     "python_messages": [{"type", "hex", "fields"}], # random messages encoded by Python
     "python_bad": [{"type", "what", "hex", "kind"}], # bad payloads made in Python
     "topics": [{"key", "message"}],                 # for IN's "topics" and "vehicle"
     "names": [true | false],                        # IN's "names": valid vehicle ids?
     "codes": {"StateSource": {"0": "measured", …}, …}}  # every code table

Exits non-zero only when it cannot run; every verdict is left to the Rust test.
"""

import json
import math
import pathlib
import random
import sys

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "clients" / "python" / "tests"))

from client_bad_payloads import bad_payloads  # noqa: E402
from samples import random_message  # noqa: E402

from hexa_client import (  # noqa: E402
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    CommandMode,
    DecodeError,
    HealthState,
    InvalidName,
    ServiceKind,
    SolveOutcome,
    StateSource,
    VehicleMode,
    check_name,
    message_type,
    topic,
)


def same_json(a, b):
    """Equal JSON forms (floats bit for bit up to the sign of zero; null for non-finite)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_json(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_json(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b and math.copysign(1, a) == math.copysign(1, b)
    return type(a) is type(b) and a == b


def has_null(j):
    if isinstance(j, dict):
        return any(has_null(v) for v in j.values())
    if isinstance(j, list):
        return any(has_null(v) for v in j)
    return j is None


def valid_name(name):
    try:
        check_name(name)
    except InvalidName:
        return False
    return True


def verdict(cls, data):
    try:
        m = cls.decode(data)
    except DecodeError as e:
        return {"kind": e.kind, "reencoded": None}
    return {"kind": "ok", "reencoded": m.encode(check=False).hex()}


def main() -> int:
    src, dst = sys.argv[1], sys.argv[2]
    inp = json.loads(pathlib.Path(src).read_text())
    out = {
        "schema_version": SCHEMA_VERSION,
        "tags": {cls.NAME: tag for tag, cls in MESSAGE_TYPES.items()},
        "vectors": [],
        "payloads": [],
        "python_messages": [],
        "python_bad": [],
    }
    for v in inp["vectors"]:
        cls = message_type(v["type"])
        data = bytes.fromhex(v["hex"])
        r = {"name": v["name"], "fields_match": False, "decoded": None, "reencoded": None,
             "from_fields": None}
        try:
            m = cls.decode(data)
        except DecodeError as e:
            r["error"] = f"{e.kind}: {e}"
            out["vectors"].append(r)
            continue
        r["decoded"] = m.to_json()
        r["fields_match"] = same_json(m.to_json(), v["fields"])
        r["reencoded"] = m.encode(check=False).hex()
        # Built from the serde JSON alone (not the bytes), where it is lossless.
        if not has_null(v["fields"]):
            r["from_fields"] = cls.from_json(v["fields"]).encode().hex()
        out["vectors"].append(r)
    for p in inp["payloads"]:
        out["payloads"].append(verdict(message_type(p["type"]), bytes.fromhex(p["hex"])))
    rng = random.Random(int(inp.get("seed", 19)))
    for cls in MESSAGE_TYPES.values():
        for _ in range(100):
            m = random_message(cls, rng)
            out["python_messages"].append(
                {"type": cls.NAME, "hex": m.encode().hex(), "fields": m.to_json()}
            )
    for cls in MESSAGE_TYPES.values():
        for what, data, kind in bad_payloads(cls.NAME):
            out["python_bad"].append({"type": cls.NAME, "what": what, "hex": data.hex(),
                                      "kind": kind})
    vehicle = inp.get("vehicle", "hexa1")
    out["topics"] = [
        {"key": topic(name).key(vehicle), "message": topic(name).message.NAME}
        for name in inp.get("topics", [])
    ]
    out["names"] = [valid_name(n) for n in inp.get("names", [])]
    out["codes"] = {
        cls.__name__: {str(int(m)): m.label for m in cls}
        for cls in (StateSource, CommandMode, SolveOutcome, ServiceKind, HealthState, VehicleMode)
    }
    pathlib.Path(dst).write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
