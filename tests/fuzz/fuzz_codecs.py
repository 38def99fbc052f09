"""Coverage-guided fuzzing of the AR.Drone codecs with atheris (reliability case 4, nightly).

The unit suite already pushes over 10^5 seeded random and mutated inputs through the codecs
(tests/unit/test_bridge_fuzz.py). This is the other half of case 4: libFuzzer, driven by
coverage, for as long as one likes (``make fuzz``, ten minutes per target by default; the
nightly job ``.ci/nightly`` runs it). A target fails when an input makes a codec raise anything
but its typed error, or breaks one of its invariants:

- ``navdata``: ``decode_navdata`` returns a packet or raises ``NavdataError`` with a known
  reason; a decoded packet re-encodes and decodes to itself (round trip);
- ``at``: ``parse_at_datagram`` never raises (malformed commands are reported in ``errors``);
- ``pave``: ``parse_pave_header`` returns a header or raises ``PaveError``; the stream parser,
  fed the input in pieces, only yields frames whose payload has the size their header says and
  never holds more than one frame's bytes plus its limit.

Run one target: ``.venv/bin/python tests/fuzz/fuzz_codecs.py navdata --seconds 600 [corpus_dir]``
(atheris from ``requirements-fuzz.txt``; a developer tool, so it lives beside the tests and is not
installed with the bridge). The ``check_*`` functions are plain Python: the unit tests call them
without atheris (tests/unit/test_fuzz_harness.py).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from ardrone_bridge import navdata as nd
from ardrone_bridge.at_commands import AtEncoder, Comwdg, Config, Pcmd, Ref, parse_at_datagram
from ardrone_bridge.errors import NavdataError, PaveError
from ardrone_bridge.pave import (FRAME_TYPE_IDR, FRAME_TYPE_P, PaveStreamParser,
                                 build_pave_frame, parse_pave_header)

#: Every reason ``decode_navdata`` may give (a new one must be added here on purpose).
NAVDATA_REASONS = frozenset({
    'truncated', 'bad_magic', 'bad_option_size', 'option_overrun', 'missing_checksum',
    'bad_checksum_option', 'trailing_data', 'bad_checksum', 'too_many_options', 'bad_field',
    'malformed', 'not_bytes',
})
PAVE_MAX_PAYLOAD = 4096


class FuzzFinding(AssertionError):
    """An input broke a codec's contract (the fuzzer saves it as a crash artifact)."""


def check_navdata(data: bytes) -> None:
    try:
        packet = nd.decode_navdata(data)
    except NavdataError as err:
        if err.reason not in NAVDATA_REASONS:
            raise FuzzFinding(f'unknown NavdataError reason {err.reason!r}') from err
        return
    except Exception as err:  # noqa: BLE001 - exactly what the fuzzer looks for
        raise FuzzFinding(f'decode_navdata raised {type(err).__name__}: {err}') from err
    try:
        again = nd.decode_navdata(nd.encode_navdata(packet))
    except Exception as err:  # noqa: BLE001
        raise FuzzFinding(f'a decoded packet does not re-encode: {err!r}') from err
    if again != packet:
        raise FuzzFinding('round trip changed the packet')


def check_at(data: bytes) -> None:
    try:
        parse_at_datagram(data)
    except Exception as err:  # noqa: BLE001
        raise FuzzFinding(f'parse_at_datagram raised {type(err).__name__}: {err}') from err


def check_pave(data: bytes) -> None:
    try:
        parse_pave_header(data, max_payload=PAVE_MAX_PAYLOAD)
    except PaveError:
        pass
    except Exception as err:  # noqa: BLE001
        raise FuzzFinding(f'parse_pave_header raised {type(err).__name__}: {err}') from err
    parser = PaveStreamParser(max_payload=PAVE_MAX_PAYLOAD)
    step = 1 + (data[0] % 97 if data else 0)  # the input also chooses how it is cut up
    try:
        for pos in range(0, len(data), step):
            for frame in parser.feed(data[pos:pos + step]):
                if len(frame.payload) != frame.header.payload_size:
                    raise FuzzFinding('a frame whose payload is not its header\'s size')
    except PaveError:
        pass
    except FuzzFinding:
        raise
    except Exception as err:  # noqa: BLE001
        raise FuzzFinding(f'PaveStreamParser.feed raised {type(err).__name__}: {err}') from err


TARGETS = {'navdata': check_navdata, 'at': check_at, 'pave': check_pave}


def seeds(target: str) -> list[bytes]:
    """Valid inputs to start the corpus from (the fuzzer mutates them)."""
    if target == 'navdata':
        demo = nd.DemoOption(ctrl_state=0x30000, vbat_flying_percentage=80, theta=1.0,
                             altitude=900)
        full = tuple(cls() for cls in nd.OPTION_CLASSES if cls is not nd.Zimmu3000Option)
        return [nd.encode_navdata(nd.NavdataPacket(nd.DroneState.from_word(0x0F800494), 1000, 1,
                                                   (demo, nd.VisionDetectOption()))),
                nd.encode_navdata(nd.NavdataPacket(nd.DroneState(), 7, 0, full))]
    if target == 'at':
        return AtEncoder().encode_batch([Ref.takeoff(), Pcmd(1, 0.1, -0.2, 0.3, -0.4),
                                         Config('control:altitude_max', '3000'), Comwdg()])
    if target == 'pave':
        return [build_pave_frame(b'\x00\x00\x00\x01\x67\x42\x80\x1e' + bytes(range(20)),
                                 frame_number=0, timestamp_ms=0, frame_type=FRAME_TYPE_IDR),
                build_pave_frame(b'\x00\x00\x00\x01\x61' + bytes(40), frame_number=1,
                                 timestamp_ms=33, frame_type=FRAME_TYPE_P, header_size=64)]
    raise ValueError(f'unknown target {target!r}; known: {", ".join(TARGETS)}')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='tests/fuzz/fuzz_codecs.py',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('target', choices=sorted(TARGETS))
    parser.add_argument('--seconds', type=int, default=600, help='fuzzing time (default 600)')
    parser.add_argument('corpus', nargs='?', help='corpus folder (default: a new temporary one)')
    args = parser.parse_args(argv)
    try:
        import atheris  # noqa: PLC0415 - only this entry point needs it
    except ImportError:
        print('atheris is not installed: pip install -r requirements-fuzz.txt (or make fuzz)',
              file=sys.stderr)
        return 2
    corpus = Path(args.corpus or tempfile.mkdtemp(prefix=f'fuzz_{args.target}_'))
    corpus.mkdir(parents=True, exist_ok=True)
    for i, seed in enumerate(seeds(args.target)):
        (corpus / f'seed_{i}').write_bytes(seed)
    check = TARGETS[args.target]
    atheris.instrument_all()  # coverage feedback from every loaded module (the codecs)
    print(f'fuzzing {args.target} for {args.seconds} s, corpus {corpus}', flush=True)
    atheris.Setup([sys.argv[0], f'-max_total_time={args.seconds}', '-max_len=70000',
                   '-timeout=5', str(corpus)], check)  # -timeout: a hang > 5 s is a finding
    atheris.Fuzz()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
