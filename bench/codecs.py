"""Benchmark of the codecs' per-input decode time (bound: 5 ms per input).

``run()`` decodes several classes of inputs many times each and returns, per
class, the median, 99th percentile and maximum time of one decode in
milliseconds over all samples, and ``worst_input_ms``: the slowest input of the
class, each input timed by its best of ``repeat`` runs (this removes OS
scheduling hiccups of a busy machine, which ``max_ms`` still contains).
``within_bound`` is ``worst_input_ms < BOUND_MS``. Not a unit test: timing
depends on the machine. Run ``python -m bench.codecs``.
"""

from __future__ import annotations

import gc
import json
import statistics
import struct
import time
from collections.abc import Callable

import numpy as np
from ardrone_bridge.at_commands import AtEncoder, Config, Pcmd, Ref, parse_at_datagram
from ardrone_bridge.errors import BridgeProtocolError
from ardrone_bridge.pave import PaveStreamParser, parse_pave_header
from ardrone_bridge.video import H264Decoder, PaveVideoEncoder

from ardrone_bridge import navdata as nd

__all__ = ["BOUND_MS", "run", "main"]

#: Budget for decoding one input of any class [ms].
BOUND_MS = 5.0


def _time_each(
    fn: Callable[[bytes], object], inputs: list[bytes], repeat: int
) -> list[list[float]]:
    """``times[k]`` = the ``repeat`` durations [ms] of ``fn(inputs[k])``."""
    times: list[list[float]] = [[] for _ in inputs]
    for _ in range(repeat):
        for k, data in enumerate(inputs):
            t0 = time.perf_counter()
            try:
                fn(data)
            except BridgeProtocolError:
                pass
            times[k].append((time.perf_counter() - t0) * 1000.0)
    return times


def _mutations(seed: bytes, rng: np.random.Generator, n: int) -> list[bytes]:
    out = []
    for _ in range(n):
        b = bytearray(seed)
        for _ in range(int(rng.integers(1, 6))):
            b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
        out.append(bytes(b[: int(rng.integers(len(b) // 2, len(b) + 1))]))
    return out


def run(repeat: int = 20, seed: int = 1) -> dict[str, dict[str, float]]:
    """Time one decode per input class (garbage collector paused while timing).

    Args:
        repeat: passes over each class's inputs.
        seed: random seed of the generated inputs.
    Returns:
        ``{class: {"median_ms", "p99_ms", "max_ms", "worst_input_ms", "n",
        "within_bound"}}``.
    """
    rng = np.random.default_rng(seed)
    demo = nd.encode_navdata(nd.NavdataPacket(
        nd.DroneState.from_word(0x0F800494), 1, 1, (nd.DemoOption(), nd.VisionDetectOption())))
    full = nd.encode_navdata(nd.NavdataPacket(
        nd.DroneState(), 2, 0,
        tuple(c() for c in nd.OPTION_CLASSES if c is not nd.Zimmu3000Option)))
    bootstrap = bytes.fromhex("88776655100c804f0100000000000000ffff0800a6020000")
    garbage = [bytes(rng.integers(0, 256, int(rng.integers(0, 2500)), dtype=np.uint8))
               for _ in range(50)]
    hostile_body = struct.pack("<IIII", nd.NAVDATA_MAGIC, 0, 1, 0) + struct.pack("<HH", 99, 4) * 16370
    hostile = hostile_body + struct.pack("<HHI", 0xFFFF, 8, nd.navdata_checksum(hostile_body))
    at_tick = AtEncoder().encode_batch([Ref.takeoff(), Pcmd(1, 0.1, -0.2, 0.3, 0.4)])[0]
    at_full = AtEncoder().encode_batch([Config(f"custom:k{i}", "x" * 40) for i in range(18)])[0]

    enc = PaveVideoEncoder()
    images = []
    for i in range(16):
        img = np.zeros((360, 640, 3), np.uint8)
        img[100:200, (i * 20) % 560 : (i * 20) % 560 + 80] = (0, 0, 255)
        images.append(img)
    pave_frames = [f for i, img in enumerate(images) for f in enc.encode(img, 33 * i)]
    stream = b"".join(pave_frames)
    chunks = [stream[k : k + 1460] for k in range(0, len(stream), 1460)]

    classes: dict[str, tuple[Callable[[bytes], object], list[bytes]]] = {
        "navdata_bootstrap_24B": (nd.decode_navdata, [bootstrap]),
        "navdata_demo_500B": (nd.decode_navdata, [demo]),
        f"navdata_full_{len(full)}B": (nd.decode_navdata, [full]),
        "navdata_mutated": (nd.decode_navdata, _mutations(full, rng, 50)),
        "navdata_random": (nd.decode_navdata, garbage),
        "navdata_hostile_64KB": (nd.decode_navdata, [hostile]),
        "at_tick": (parse_at_datagram, [at_tick]),
        "at_1024B": (parse_at_datagram, [at_full]),
        "at_mutated": (parse_at_datagram, _mutations(at_full, rng, 50)),
        "pave_header": (parse_pave_header, pave_frames[:2]),
        "pave_header_mutated": (parse_pave_header, _mutations(pave_frames[1][:68], rng, 50)),
    }
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _run_classes(classes, chunks, pave_frames, repeat)
    finally:
        if gc_was_enabled:
            gc.enable()


def _run_classes(
    classes: dict[str, tuple[Callable[[bytes], object], list[bytes]]],
    chunks: list[bytes],
    pave_frames: list[bytes],
    repeat: int,
) -> dict[str, dict[str, float]]:
    results: dict[str, dict[str, float]] = {}
    for name, (fn, inputs) in classes.items():
        times = _time_each(fn, inputs, repeat)
        results[name] = _summary(times)

    # Stream parsing: time per 1460-byte TCP chunk (stateful: replayed in order).
    times = [[] for _ in chunks]
    for _ in range(repeat):
        parser = PaveStreamParser()
        for k, chunk in enumerate(chunks):
            t0 = time.perf_counter()
            parser.feed(chunk)
            times[k].append((time.perf_counter() - t0) * 1000.0)
    results["pave_stream_chunk_1460B"] = _summary(times)

    # H.264 640x360 decode per access unit (IDR and P mixed, decoded in order).
    times = [[] for _ in pave_frames]
    for _ in range(max(1, repeat // 4)):
        decoder = H264Decoder()
        for k, frame in enumerate(pave_frames):
            payload = frame[struct.unpack_from("<H", frame, 6)[0] :]
            t0 = time.perf_counter()
            decoder.decode(payload)
            times[k].append((time.perf_counter() - t0) * 1000.0)
    results["h264_decode_640x360"] = _summary(times)
    return results


def _summary(per_input: list[list[float]]) -> dict[str, float]:
    samples = sorted(t for times in per_input for t in times)
    worst_input = max(min(times) for times in per_input)
    return {
        "median_ms": round(statistics.median(samples), 4),
        "p99_ms": round(samples[min(len(samples) - 1, int(0.99 * len(samples)))], 4),
        "max_ms": round(samples[-1], 4),
        "worst_input_ms": round(worst_input, 4),
        "n": len(samples),
        "within_bound": worst_input < BOUND_MS,
    }


def main() -> None:
    """Print :func:`run`'s result as JSON."""
    print(json.dumps(run(), indent=2))


if __name__ == "__main__":
    main()
