"""How fast the recorder writes without losing a message (not a test).

Starts a router and the recorder (``python -m services.recorder FILE``) as separate
processes on a free loopback port, then a publisher process that sends
``ObstacleSet`` messages (msgpack, one obstacle; about 150 bytes) at a target rate
for a few seconds. After the publisher is done the recorder gets SIGTERM; the file
is read back with ``mcap``'s reader and every sequence number is checked: sent,
recorded, lost, duplicated, achieved rate, file size.

    .venv/bin/python benchmarks/bench_recorder.py [--rates 10000 20000 0]
        [--seconds 5] [--size 150] [--congestion block|drop]
        [--writers foxglove mcap] [--inspect-seconds 120]

A rate of 0 publishes as fast as the publisher can. Each rate runs once per MCAP
writer (foxglove-sdk's Rust writer and ``mcap``'s pure-Python one, the
recorder's ``--writer``), on the same channels. Then ``tlgc inspect``'s
summary is timed on a synthetic session (two robots at 100 Hz, perception at
10 Hz, a skill, the Foxglove channels), per MB of file. ``publish`` is also the load
generator of ``tests/integration/test_recording.py``:

    .venv/bin/python benchmarks/bench_recorder.py publish --connect tcp/127.0.0.1:P
        --rate 12000 --seconds 3
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

KEY = "tlgc/v1/world/obstacles"  # a key of the registry: the recorder transcodes it


def publish(endpoint: str, rate: float, seconds: float, size: int, block: bool) -> dict:
    """Publish ObstacleSet seq 0..n-1 at ``rate`` per second; return what was sent."""
    import numpy as np
    import zenoh

    from schemas.base import Array, to_wire
    from schemas.world import Obstacle, ObstacleSet, PointCloud, Sphere
    from services.common.config import loopback_config
    from services.common.transport import encoding_of

    n = int(rate * seconds) if rate > 0 else 10**9
    pad = max(0, size - 150) // 24  # extra cloud points to reach about ``size`` bytes
    obstacles = [
        Obstacle(id="ball", geometry=Sphere(center=(0.4, 0.0, 0.3), radius=0.05))
    ]
    if pad:
        pts = np.random.default_rng(0).normal(size=(pad, 3))
        cloud = PointCloud(points=Array.from_numpy(pts))
        obstacles.append(Obstacle(id="cloud", geometry=cloud))
    template = ObstacleSet(stamp_ns=0, seq=0, source="bench", obstacles=obstacles)
    conf = loopback_config("client", connect=[endpoint], connect_timeout_ms=10_000)
    congestion = (
        zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
    )
    with zenoh.open(conf) as session:
        pub = session.declare_publisher(
            KEY,
            encoding=encoding_of(ObstacleSet),
            congestion_control=congestion,
            reliability=zenoh.Reliability.RELIABLE,
        )
        time.sleep(0.5)  # let the subscription reach this session
        batch = 50  # messages per tick: the rate is held over each batch
        payloads = [b""] * batch
        start = time.perf_counter()
        deadline = start + seconds
        sent = 0
        while sent < n and time.perf_counter() < deadline:
            k = min(batch, n - sent)
            stamp = time.time_ns()
            for j in range(k):
                payloads[j] = to_wire(
                    template.model_copy(update={"seq": sent + j, "stamp_ns": stamp})
                )
            for j in range(k):
                pub.put(payloads[j])
            sent += k
            if rate > 0:
                wait = start + sent / rate - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
        elapsed = time.perf_counter() - start
        time.sleep(0.2)
        pub.undeclare()
    return {
        "sent": sent,
        "seconds": elapsed,
        "rate": sent / elapsed,
        "bytes": len(payloads[0]),
    }


def count_recorded(path: Path) -> dict:
    """Read back the recording: seqs on the obstacle channel, file facts."""
    from mcap.reader import make_reader

    from services.recordings.reader import JsonDecoderFactory

    seqs = []
    times = []
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        summary = reader.get_summary()
        for _s, _c, m, msg in reader.iter_decoded_messages(topics=[KEY]):
            seqs.append(msg.seq)
            times.append(m.log_time)
    stats = summary.statistics if summary else None
    return {
        "recorded": len(seqs),
        "distinct": len(set(seqs)),
        "max_seq": max(seqs, default=-1),
        # log_time is when the writer took the sample: its rate while it was busy
        "writer_rate": len(times) / max(1e-9, (max(times) - min(times)) / 1e9)
        if len(times) > 1
        else 0.0,
        "file_bytes": path.stat().st_size,
        "chunks": stats.chunk_count if stats else 0,
        "messages_in_file": stats.message_count if stats else 0,
    }


def wait_for_recorder(endpoint: str, timeout: float = 30.0) -> None:
    """Wait for the recorder's liveliness token: it is subscribed from then on."""
    from services.common.health import wait_alive
    from services.common.settings import ServiceSettings
    from services.common.transport import open_client

    deadline = time.monotonic() + timeout
    while True:
        try:
            settings = ServiceSettings(router=endpoint, timeout_s=2.0)
            with open_client(settings) as session:
                wait_alive(session, ["recorder"], timeout=timeout)
            return
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def run_one(
    rate: float,
    seconds: float,
    size: int,
    block: bool,
    tmp: Path,
    viz: bool = False,
    writer: str = "foxglove",
) -> dict:
    from services.common.config import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("TLGC_", "ZENOH_"))}
    env["TLGC_LOG_LEVEL"] = "WARNING"
    out = tmp / f"bench-{writer}-{int(rate)}-{size}.mcap"
    py = [sys.executable, "-m"]
    router = subprocess.Popen(
        [*py, "services.router", "--listen", endpoint], cwd=ROOT, env=env
    )
    recorder = subprocess.Popen(
        [
            *py,
            "services.recorder",
            str(out),
            "--connect",
            endpoint,
            *([] if viz else ["--no-viz"]),
            "--writer",
            writer,
        ],
        cwd=ROOT,
        env=env,
    )
    try:
        wait_for_recorder(endpoint)
        sent = publish(endpoint, rate, seconds, size, block)
        time.sleep(0.5)
        recorder.send_signal(signal.SIGTERM)
        recorder.wait(60)
        got = count_recorded(out)
    finally:
        for p in (recorder, router):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                p.wait(20)
    lost = sent["sent"] - got["distinct"]
    return {
        "writer": writer,
        "target_rate": rate,
        **sent,
        **got,
        "lost": lost,
        "duplicates": got["recorded"] - got["distinct"],
        "bytes_per_message_in_file": got["file_bytes"] / max(1, got["recorded"]),
    }


def synthetic_session(path: Path, seconds: float) -> int:
    """Write a session of ``seconds`` simulated time as the recorder would."""
    import hashlib

    import numpy as np

    import tlgc
    from schemas.base import to_wire
    from schemas.orientation import Quaternion
    from schemas.robot import RobotState
    from schemas.skills import EncodeOptions, ModelReply, ModelUpdate, SkillInfo
    from schemas.world import Landmark, LandmarkSet, Obstacle, ObstacleSet, Sphere
    from services.common.transport import encoding_of
    from services.observation.fanout import Fanout
    from services.observation.tap import Received
    from services.recordings.writer import McapRecording
    from services.scene.viewer import Visualizer

    recording = McapRecording(path)
    fanout = Fanout(recording, visualizer=Visualizer())
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=4, n_points=80, rng=np.random.default_rng(5)
    )
    model = tlgc.encode(demos, cross_section="circle")
    blob = tlgc.model_to_bytes(model)
    info = SkillInfo(
        name="reach",
        revision=1,
        kind="learned",
        created_ns=1,
        n_demos=4,
        n_points=model.n_points,
        options=EncodeOptions(cross_section="circle"),
        model_sha256=hashlib.sha256(blob).hexdigest(),
        model_size=len(blob),
    )
    t0 = 1_800_000_000 * 10**9

    def put(key: str, msg: object, t: int) -> None:
        enc = str(encoding_of(type(msg)))  # type: ignore[arg-type]
        fanout.record(Received(key, enc, to_wire(msg), "put", t, t))  # type: ignore[arg-type]

    update = ModelUpdate(
        name="reach", event="learned", revision=1, stamp_ns=t0, info=info
    )
    put("tlgc/v1/skills/updates", update, t0)
    fanout.record_model(ModelReply(info=info, model=blob), t0 + 1)
    joints = [f"j{k}" for k in range(7)]
    for i in range(int(seconds * 100)):
        t = t0 + i * 10_000_000
        executing = (i // 300) % 2 == 1
        for robot in ("jaco", "sawyer"):
            q = np.sin(np.arange(7) + i / 50)
            state = RobotState(
                robot=robot,
                stamp_ns=t,
                sim_time=i / 100,
                joint_names=joints,
                positions=list(q),
                velocities=list(np.cos(q)),
                ee_position=(0.4 + 0.1 * q[0], 0.0, 0.3),
                ee_orientation=Quaternion.identity(),
                mode="executing" if executing else "idle",
                goal_id="reach" if executing else "",
            )
            put(f"tlgc/v1/robots/{robot}/state", state, t + 1)
        if i % 10 == 0:
            ball = Sphere(center=(0.4, 0.01 * np.sin(i / 100), 0.3), radius=0.05)
            put(
                "tlgc/v1/world/obstacles",
                ObstacleSet(
                    stamp_ns=t, seq=i, obstacles=[Obstacle(id="b", geometry=ball)]
                ),
                t + 2,
            )
            start = Landmark(name="start", position=(0.0, 0.1, 0.2))
            put(
                "tlgc/v1/world/landmarks",
                LandmarkSet(stamp_ns=t, seq=i, landmarks=[start]),
                t + 3,
            )
        if i % 100 == 0:
            fanout.tick()
    fanout.close()
    recording.close()
    return recording.messages


def time_inspect(tmp: Path, seconds: float) -> dict:
    """Time ``summarize`` (what ``tlgc inspect`` prints) on a synthetic session."""
    from services.recordings.summary import summarize

    path = tmp / "session.mcap"
    written = synthetic_session(path, seconds)
    calls = []
    start = time.perf_counter()
    summary = summarize(path, progress=lambda done, total: calls.append(done))
    elapsed = time.perf_counter() - start
    mb = path.stat().st_size / 1e6
    return {
        "session_s": seconds,
        "file_mb": mb,
        "messages": summary.messages,
        "recorder_says": written,
        "summarize_s": elapsed,
        "s_per_mb": elapsed / mb,
        "progress_calls": len(calls),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="cmd")
    p = sub.add_parser("publish", help="the load generator")
    p.add_argument("--connect", required=True)
    p.add_argument("--rate", type=float, default=10_000)
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--size", type=int, default=150)
    p.add_argument("--congestion", choices=["block", "drop"], default="block")
    parser.add_argument("--rates", type=float, nargs="+", default=[10_000, 20_000, 0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--size", type=int, default=150)
    parser.add_argument("--congestion", choices=["block", "drop"], default="block")
    parser.add_argument(
        "--viz", action="store_true", help="also write the Foxglove channels"
    )
    parser.add_argument(
        "--writers",
        nargs="+",
        default=["foxglove", "mcap"],
        choices=["foxglove", "mcap"],
    )
    parser.add_argument("--inspect-seconds", type=float, default=120.0)
    args = parser.parse_args()
    if args.cmd == "publish":
        result = publish(
            args.connect, args.rate, args.seconds, args.size, args.congestion == "block"
        )
        print(json.dumps(result), flush=True)
        return 0
    tmp = Path(tempfile.mkdtemp(prefix="tlgc-bench-rec-"))
    rows = []
    for rate in args.rates:
        for writer in args.writers:
            block = args.congestion == "block"
            row = run_one(rate, args.seconds, args.size, block, tmp, args.viz, writer)
            rows.append(row)
            print(json.dumps(row), flush=True)
    inspect = time_inspect(tmp, args.inspect_seconds) if args.inspect_seconds else None
    print()
    print(
        "| writer | target [msg/s] | sent | published [msg/s] | recorded | lost | "
        "writer [msg/s] | file [bytes] | bytes/msg |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['writer']} | {int(r['target_rate']) or 'max'} | {r['sent']} | "
            f"{r['rate']:.0f} | {r['recorded']} | {r['lost']} | "
            f"{r['writer_rate']:.0f} | {r['file_bytes']} | "
            f"{r['bytes_per_message_in_file']:.1f} |"
        )
    if inspect is not None:
        print()
        print(
            "| session [s] | file [MB] | messages (inspect) | messages (recorder) | "
            "summarize [s] | [s/MB] | progress calls |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- |")
        i = inspect
        print(
            f"| {i['session_s']:.0f} | {i['file_mb']:.2f} | {i['messages']} | "
            f"{i['recorder_says']} | {i['summarize_s']:.2f} | {i['s_per_mb']:.3f} | "
            f"{i['progress_calls']} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
