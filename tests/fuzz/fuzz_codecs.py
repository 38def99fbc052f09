"""Coverage-guided fuzzing of the AR.Drone codecs with atheris (reliability case 4, nightly).

The unit suite already pushes over 10^5 seeded random and mutated inputs through the codecs
(tests/unit/test_bridge_fuzz.py). This is the other half of case 4: libFuzzer, driven by
coverage, for as long as one likes (``make fuzz``, ten minutes per target by default; the
nightly job ``.ci/nightly`` runs it). Each target holds the codec to the contract its docstring
states (``CONTRACTS``; tests/unit/test_fuzz_harness.py checks that the two list the same
reasons). A target fails when an input makes a codec raise anything but its typed error with a
reason its docstring gives for that input, or breaks one of its invariants:

- ``navdata``: ``decode_navdata`` returns a packet or raises ``NavdataError`` with a documented
  reason; a decoded packet re-encodes and decodes to itself (round trip);
- ``at``: ``parse_at_datagram`` returns the commands (malformed ones reported in ``errors``), or
  rejects a datagram over ``MAX_DATAGRAM_BYTES`` with ``AtCommandError('too_long')``;
- ``pave``: ``parse_pave_header`` returns a header or raises ``PaveError`` with a documented
  reason; the stream parser, fed the input in pieces, never raises, only yields frames whose
  payload has the size their header says, and never holds more than
  ``max(max_payload, MAX_HEADER_SIZE)`` bytes between calls.

A documented reason that only a bug can produce (``malformed``: the codec caught one of its own
internal exceptions) is a finding too.

Run one target: ``.venv/bin/python tests/fuzz/fuzz_codecs.py navdata --seconds 600 [corpus_dir]``
(atheris from ``requirements-fuzz.txt``; a developer tool, so it lives beside the tests and is not
installed with the bridge). The ``check_*`` functions are plain Python: the unit tests call them
without atheris (tests/unit/test_fuzz_harness.py).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ardrone_bridge import navdata as nd
from ardrone_bridge.at_commands import (MAX_DATAGRAM_BYTES, AtEncoder, Comwdg, Config, Pcmd, Ref,
                                        parse_at_datagram)
from ardrone_bridge.errors import AtCommandError, BridgeProtocolError, NavdataError, PaveError
from ardrone_bridge.pave import (FRAME_TYPE_IDR, FRAME_TYPE_P, MAX_HEADER_SIZE, PaveStreamParser,
                                 build_pave_frame, parse_pave_header)

PAVE_MAX_PAYLOAD = 4096
#: Where ``make fuzz`` keeps corpora and crash artifacts (ignored by git).
DEFAULT_WORK_DIR = Path(__file__).resolve().parents[2] / 'build' / 'fuzz'


def _is_bytes(data) -> bool:
    return isinstance(data, (bytes, bytearray, memoryview))


@dataclass(frozen=True)
class Contract:
    """What a codec function's docstring promises (its ``Raises:`` section).

    Attributes:
        function: the codec entry point (its docstring lists the reasons in double backquotes).
        error: the one exception type it may raise.
        reasons: reason -> the inputs it is the right answer for (a reason given for another
            input is a finding, e.g. ``too_long`` for a short datagram).
        bug_reasons: documented reasons that only an internal error produces (always a finding).
    """

    function: Callable
    error: type[BridgeProtocolError]
    reasons: dict[str, Callable[[bytes], bool]]
    bug_reasons: frozenset[str] = field(default_factory=frozenset)

    @property
    def documented(self) -> frozenset[str]:
        return frozenset(self.reasons) | self.bug_reasons

    def call(self, data: bytes, *args, **kwargs):
        """The function's result, or None after a typed error the contract allows for ``data``."""
        name = self.function.__name__
        try:
            return self.function(data, *args, **kwargs)
        except self.error as err:
            if err.reason in self.bug_reasons:
                raise FuzzFinding(f'{name} caught an internal error: {err}') from err
            allowed = self.reasons.get(err.reason)
            if allowed is None:
                raise FuzzFinding(f'{name}: undocumented {type(err).__name__} reason '
                                  f'{err.reason!r}') from err
            if not allowed(data):
                raise FuzzFinding(f'{name}: {err.reason!r} for an input it does not '
                                  f'describe ({len(data)} bytes): {err}') from err
            return None
        except Exception as err:  # noqa: BLE001 - exactly what the fuzzer looks for
            raise FuzzFinding(f'{name} raised {type(err).__name__}: {err}') from err


def _any(_data) -> bool:
    return True


CONTRACTS = {
    'navdata': Contract(
        nd.decode_navdata, NavdataError,
        {'not_bytes': lambda d: not _is_bytes(d),
         **{r: _any for r in ('truncated', 'bad_magic', 'bad_option_size', 'option_overrun',
                              'too_many_options', 'missing_checksum', 'bad_checksum_option',
                              'trailing_data', 'bad_checksum')}},
        frozenset({'malformed'})),
    'at': Contract(
        parse_at_datagram, AtCommandError,
        {'not_bytes': lambda d: not _is_bytes(d),
         'too_long': lambda d: len(d) > MAX_DATAGRAM_BYTES}),
    'pave': Contract(
        parse_pave_header, PaveError,
        {'not_bytes': lambda d: not _is_bytes(d),
         **{r: _any for r in ('truncated', 'bad_signature', 'bad_header_size',
                              'payload_too_large')}},
        frozenset({'malformed'})),
}


class FuzzFinding(AssertionError):
    """An input broke a codec's contract (the fuzzer saves it as a crash artifact)."""


def check_navdata(data: bytes) -> None:
    packet = CONTRACTS['navdata'].call(data)
    if packet is None:
        return
    try:
        again = nd.decode_navdata(nd.encode_navdata(packet))
    except Exception as err:  # noqa: BLE001
        raise FuzzFinding(f'a decoded packet does not re-encode: {err!r}') from err
    if again != packet:
        raise FuzzFinding('round trip changed the packet')


def check_at(data: bytes) -> None:
    CONTRACTS['at'].call(data)


def check_pave(data: bytes) -> None:
    CONTRACTS['pave'].call(data, max_payload=PAVE_MAX_PAYLOAD)
    parser = PaveStreamParser(max_payload=PAVE_MAX_PAYLOAD)
    step = 1 + (data[0] % 97 if data else 0)  # the input also chooses how it is cut up
    bound = max(PAVE_MAX_PAYLOAD, MAX_HEADER_SIZE)
    try:
        for pos in range(0, len(data), step):
            for frame in parser.feed(data[pos:pos + step]):
                if len(frame.payload) != frame.header.payload_size:
                    raise FuzzFinding('a frame whose payload is not its header\'s size')
            if len(parser._buffer) > bound:  # noqa: SLF001 - the documented memory bound
                raise FuzzFinding(f'the stream parser holds {len(parser._buffer)} bytes '
                                  f'> {bound}')
    except FuzzFinding:
        raise
    except Exception as err:  # noqa: BLE001 - "never raises on stream content"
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
    parser.add_argument('corpus', nargs='?',
                        help='corpus folder (default: build/fuzz/<target>/corpus)')
    parser.add_argument('--artifacts', type=Path, default=None,
                        help='where crash inputs go (default: build/fuzz/<target>/)')
    args = parser.parse_args(argv)
    try:
        import atheris  # noqa: PLC0415 - only this entry point needs it
    except ImportError:
        print('atheris is not installed: pip install -r requirements-fuzz.txt (or make fuzz)',
              file=sys.stderr)
        return 2
    work = DEFAULT_WORK_DIR / args.target
    corpus = Path(args.corpus) if args.corpus else work / 'corpus'
    corpus.mkdir(parents=True, exist_ok=True)
    artifacts = args.artifacts or work
    artifacts.mkdir(parents=True, exist_ok=True)
    for i, seed in enumerate(seeds(args.target)):
        (corpus / f'seed_{i}').write_bytes(seed)
    check = TARGETS[args.target]
    atheris.instrument_all()  # coverage feedback from every loaded module (the codecs)
    print(f'fuzzing {args.target} for {args.seconds} s, corpus {corpus}, crash artifacts in '
          f'{artifacts}', flush=True)
    atheris.Setup([sys.argv[0], f'-max_total_time={args.seconds}', '-max_len=70000',
                   '-timeout=5', '-print_final_stats=1', f'-artifact_prefix={artifacts}/',
                   str(corpus)], check)  # -timeout: a hang > 5 s is a finding
    atheris.Fuzz()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
