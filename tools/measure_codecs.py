"""What the hand-written CDR codec (bag/cdr.py) and MCAP writer (bag/mcapfile.py) save
against the general libraries, per message.

Codec: sensor_msgs/JointState in the two layouts the package writes -- the flywheel input
(1 joint, position, velocity, effort) and the output joint_states (5 joints, position and
velocity) -- encoded and decoded by bag/cdr.py (vectorised over a block), by
rclpy.serialization (one message object at a time, objects built beforehand) and by
rosbags' serialize_cdr / deserialize_cdr. Writer: the 5-joint messages (132 bytes) into
an uncompressed MCAP, chunked, file on tmpfs or disk as TMPDIR says, finalised, through
BagWriter.write_many (the whole rosbag2 bag: metadata.yaml, rosbag2 records), McapFile
alone, the mcap library's Writer, foxglove-sdk's MCAP writer (if installed) and rosbags'
rosbag2 Writer (MCAP storage).

Each figure: the best of ``--repeat`` runs of ``--n`` messages, divided by n (best of, as
the other engineers' processes share the cores). Run from the checkout:

    .venv/bin/python tools/measure_codecs.py [--n 20000] [--repeat 7] [--json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from powertrain_sim.bag import BagWriter, Topic, WriteBatch
from powertrain_sim.bag.cdr import JointStateLayout, decode_joint_states, decode_joint_velocity
from powertrain_sim.bag.mcapfile import McapFile
from powertrain_sim.bag.recorder import Recorder
from powertrain_sim.bag.schemas import schema_text
from powertrain_sim.outputs import JOINTS

JS = "sensor_msgs/msg/JointState"
T0 = 1_767_225_600_000_000_000
LAYOUTS = {"flywheel (1 joint, pos/vel/eff)": (("flywheel",), True),
           "joint_states (5 joints, pos/vel)": (JOINTS, False)}


def best_us(fn: Callable[[], object], n: int, repeat: int) -> float:
    """Best wall time of ``fn`` over ``repeat`` runs, in us per message."""
    fn()  # warm-up: imports, caches, first allocation
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times) / n * 1e6


def _values(n: int, joints: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    ns = (T0 + np.arange(n) * 1_000_000).astype(np.int64)
    return ns, rng.normal(size=(n, joints)), rng.normal(size=(n, joints)), rng.normal(size=(n, joints))


def codec_rows(n: int, repeat: int) -> list[dict[str, Any]]:
    return [_codec_row(label, names, effort, n, repeat) for label, (names, effort) in LAYOUTS.items()]


def _codec_row(label: str, names: tuple[str, ...], effort: bool, n: int, repeat: int) -> dict[str, Any]:
    from rclpy.serialization import deserialize_message, serialize_message
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import JointState

    store = get_typestore(Stores.ROS2_JAZZY)
    RbJs, RbHeader, RbTime = (store.types[t] for t in (JS, "std_msgs/msg/Header",
                                                       "builtin_interfaces/msg/Time"))
    lay = JointStateLayout.build(names, with_effort=effort)
    ns, pos, vel, eff_all = _values(n, len(names))
    eff = eff_all if effort else None
    raws = lay.encode(ns, pos, vel, eff)
    msgs, rb_msgs = [], []
    for i in range(n):
        sec, nsec = divmod(int(ns[i]), 10**9)
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        m.name = list(names)
        m.position, m.velocity = pos[i].tolist(), vel[i].tolist()
        m.effort = eff_all[i].tolist() if effort else []
        msgs.append(m)
        rb_msgs.append(RbJs(RbHeader(RbTime(sec, nsec), ""), list(names), pos[i].copy(),
                            vel[i].copy(), eff_all[i].copy() if effort else np.empty(0)))
    # the same message either way: rosbags gives the very bytes of bag/cdr.py; rclpy's
    # padding is uninitialised memory, so compare what it decodes
    assert bytes(store.serialize_cdr(rb_msgs[0], JS)) == raws[0]
    assert deserialize_message(raws[0], JointState) == msgs[0]
    return {
        "message": label, "bytes": len(raws[0]),
        "encode_us": {
            "bag/cdr.py": best_us(lambda: lay.encode(ns, pos, vel, eff), n, repeat),
            "bag/cdr.py, one a call": best_us(lambda: [lay.encode(ns[i:i + 1], pos[i:i + 1], vel[i:i + 1],
                                                                  None if eff is None else eff[i:i + 1])
                                                       for i in range(n)], n, repeat),
            "rclpy.serialization": best_us(lambda: [serialize_message(m) for m in msgs], n, repeat),
            "rosbags": best_us(lambda: [store.serialize_cdr(m, JS) for m in rb_msgs], n, repeat),
        },
        "decode_us": {
            "bag/cdr.py": best_us(lambda: decode_joint_states(raws, names), n, repeat),
            "bag/cdr.py, one a call": best_us(lambda: [decode_joint_states(raws[i:i + 1], names)
                                                       for i in range(n)], n, repeat),
            # the input path: one joint's velocity (the node: one message a call)
            "velocity only": best_us(lambda: decode_joint_velocity(raws, names[0]), n, repeat),
            "velocity only, one a call": best_us(lambda: [decode_joint_velocity(raws[i:i + 1], names[0])
                                                          for i in range(n)], n, repeat),
            "rclpy.serialization": best_us(
                lambda: [deserialize_message(r, JointState) for r in raws], n, repeat),
            "rosbags": best_us(lambda: [store.deserialize_cdr(r, JS) for r in raws], n, repeat),
        },
    }


def writer_row(n: int, repeat: int) -> dict[str, Any]:
    lay = JointStateLayout.build(JOINTS, with_effort=False)
    ns, pos, vel, _ = _values(n, len(JOINTS))
    raws = lay.encode(ns, pos, vel)
    rows = lay.encode_rows(ns, pos, vel)
    schema = schema_text(JS).encode()
    tmp = Path(tempfile.mkdtemp(prefix="measure_codecs_"))
    counter = [0]

    def fresh(name: str) -> Path:
        counter[0] += 1
        return tmp / f"{name}{counter[0]}"

    def ours_bag() -> None:
        with BagWriter(fresh("bag"), [Topic("/j", JS)]) as w:
            w.write_many(["/j"], ns, rows)

    def ours_bag_list() -> None:
        with BagWriter(fresh("bag"), [Topic("/j", JS)]) as w:
            w.write_many(["/j"], ns, raws)

    def ours_one_a_call() -> None:
        with BagWriter(fresh("bag"), [Topic("/j", JS)]) as w:
            for i, r in enumerate(raws):
                w.write("/j", int(ns[i]), r)

    def ours_batch() -> None:
        with BagWriter(fresh("bag"), [Topic("/j", JS)]) as w:
            b = WriteBatch(w)
            for i, r in enumerate(raws):
                b.add(["/j"], [int(ns[i])], [r])
            b.flush()

    def ours_recorder() -> float:
        """us a message on the caller's thread: what the node pays to record (the writing is
        the recording process's; its start and the close are left out)."""
        best = float("inf")
        for _ in range(repeat):
            rec = Recorder(fresh("rec"), [Topic("/j", JS)])
            t = time.perf_counter()
            for i, r in enumerate(raws):
                rec.add(["/j"], [int(ns[i])], [r])
                rec.settle()
            best = min(best, (time.perf_counter() - t) / n * 1e6)
            rec.close()
        return best

    def ours_mcapfile() -> None:
        with fresh("m").open("wb") as fh:
            f = McapFile(fh, "ros2", "measure")
            sid = f.add_schema(JS, "ros2msg", schema)
            cid = f.add_channel("/j", "cdr", sid, {})
            ids = np.full(n, cid, dtype=np.uint16)
            for i in range(0, n, 1000):  # chunks of 1000 messages (1 s at 1 kHz)
                f.add_messages(ids[i:i + 1000], ns[i:i + 1000], ns[i:i + 1000], rows[i:i + 1000])
                f.flush_chunk()
            f.finish()

    def mcap_writer() -> None:
        from mcap.writer import CompressionType, Writer

        with fresh("m").open("wb") as fh:
            w = Writer(fh, compression=CompressionType.NONE)
            w.start(profile="ros2", library="measure")
            sid = w.register_schema(JS, "ros2msg", schema)
            cid = w.register_channel("/j", "cdr", sid)
            for i, r in enumerate(raws):
                w.add_message(cid, int(ns[i]), r, int(ns[i]), i)
            w.finish()

    def foxglove_writer() -> None:
        import foxglove

        ctx = foxglove.Context()
        opts = foxglove.mcap.MCAPWriteOptions(compression=None, profile="ros2")
        w = foxglove.open_mcap(fresh("f").with_suffix(".mcap"), context=ctx, writer_options=opts)
        ch = foxglove.Channel("/j", schema=foxglove.Schema(name=JS, encoding="ros2msg", data=schema),
                              message_encoding="cdr", context=ctx)
        for i, r in enumerate(raws):
            ch.log(r, log_time=int(ns[i]))
        w.close()

    def rosbags_writer() -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        with Writer(fresh("r"), version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conn = w.add_connection("/j", JS, typestore=store)
            for i, r in enumerate(raws):
                w.write(conn, int(ns[i]), r)

    out: dict[str, Any] = {"message": "joint_states (5 joints, pos/vel)", "bytes": len(raws[0])}
    try:
        cands: dict[str, Callable[[], None]] = {
            "BagWriter.write_many (rows array)": ours_bag,
            "BagWriter.write_many (list of bytes)": ours_bag_list,
            "BagWriter.write (one call a message)": ours_one_a_call,
            "WriteBatch.add (one message a call)": ours_batch,
            "McapFile alone": ours_mcapfile,
            "mcap Writer": mcap_writer,
            "rosbags rosbag2 Writer (mcap)": rosbags_writer,
        }
        try:
            import foxglove  # noqa: F401

            cands["foxglove-sdk MCAP writer"] = foxglove_writer
        except ImportError:
            out["foxglove-sdk"] = "not installed"
        out["write_us"] = {k: best_us(fn, n, repeat) for k, fn in cands.items()}
        out["write_us"]["Recorder.add + settle (one message a call, the caller's thread)"] = \
            ours_recorder()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = {"n": a.n, "repeat": a.repeat, "codec": codec_rows(a.n, a.repeat),
           "write": writer_row(a.n, a.repeat)}
    if a.json:
        print(json.dumps(res, indent=2))
        return
    for row in res["codec"]:
        print(f"{row['message']}, {row['bytes']} bytes")
        for what in ("encode_us", "decode_us"):
            for k, v in row[what].items():
                print(f"  {what[:6]:6s} {k:26s} {v:7.2f} us")
    w = res["write"]
    print(f"write {w['message']}, {w['bytes']} bytes")
    for k, v in w["write_us"].items():
        print(f"  {k:40s} {v:7.2f} us")


if __name__ == "__main__":
    main()
