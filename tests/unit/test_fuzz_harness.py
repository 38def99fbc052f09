"""The atheris harness of ``make fuzz`` (tests/fuzz/fuzz_codecs.py), without atheris: its checks
pass valid and garbage inputs and report a codec that breaks its contract (negative controls)."""
from __future__ import annotations

import dataclasses
import importlib.util
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    'fuzz_codecs', Path(__file__).resolve().parents[1] / 'fuzz' / 'fuzz_codecs.py')
fz = importlib.util.module_from_spec(_spec)
sys.modules['fuzz_codecs'] = fz  # dataclasses resolve annotations through sys.modules
_spec.loader.exec_module(fz)


@pytest.mark.parametrize('target', sorted(fz.TARGETS))
def test_seeds_and_seeded_garbage_pass_the_checks(target):
    check = fz.TARGETS[target]
    rng = np.random.default_rng(7)
    for seed in fz.seeds(target):
        check(seed)
        for _ in range(300):  # a few mutations of each seed
            data = bytearray(seed)
            for _ in range(int(rng.integers(1, 6))):
                if data:
                    data[int(rng.integers(0, len(data)))] = int(rng.integers(0, 256))
            check(bytes(data[:int(rng.integers(0, len(data) + 1))]))
    check(b'')


def documented_reasons(function) -> set[str]:
    """The reasons in double backquotes of a function's ``Raises:`` section."""
    raises = function.__doc__.split('Raises:', 1)[1]
    return set(re.findall(r'``([a-z_]+)``', raises))


def with_function(monkeypatch, target, function):
    """Make the harness's ``target`` call ``function`` instead of the codec."""
    contract = dataclasses.replace(fz.CONTRACTS[target], function=function)
    monkeypatch.setitem(fz.CONTRACTS, target, contract)


@pytest.mark.parametrize('target', sorted(fz.TARGETS))
def test_each_target_holds_the_codec_to_the_reasons_its_docstring_gives(target):
    contract = fz.CONTRACTS[target]
    assert contract.documented == documented_reasons(contract.function), target
    assert contract.error.codec == target  # the codec's own error type, not a broader one


def test_a_datagram_over_the_limit_rejected_as_too_long_is_not_a_finding():
    # The false finding the nightly job reported: a typed, documented rejection.
    datagram = b'AT*REF=1,290718208\r' * 60
    assert len(datagram) > fz.MAX_DATAGRAM_BYTES
    with pytest.raises(fz.AtCommandError, match='too_long'):
        fz.parse_at_datagram(datagram)
    fz.check_at(datagram)


def test_too_long_for_a_datagram_within_the_limit_is_a_finding(monkeypatch):
    def refuses(_data):
        raise fz.AtCommandError('too_long', 'datagram of 12 bytes > 1024')
    with_function(monkeypatch, 'at', refuses)
    with pytest.raises(fz.FuzzFinding, match='does not describe'):
        fz.check_at(b'AT*REF=1,0\r')


def test_an_untyped_exception_in_the_navdata_decoder_is_a_finding(monkeypatch):
    def broken(_data):
        raise KeyError('oops')
    with_function(monkeypatch, 'navdata', broken)
    with pytest.raises(fz.FuzzFinding, match='KeyError'):
        fz.check_navdata(fz.seeds('navdata')[0])


def test_an_unknown_error_reason_is_a_finding(monkeypatch):
    def new_reason(_data):
        raise fz.NavdataError('something_new', 'a reason nobody listed')
    with_function(monkeypatch, 'navdata', new_reason)
    with pytest.raises(fz.FuzzFinding, match='something_new'):
        fz.check_navdata(b'\x88\x77\x66\x55')


@pytest.mark.parametrize('target, error', [('navdata', fz.NavdataError),
                                           ('pave', fz.PaveError)])
def test_a_wrapped_internal_error_is_a_finding(monkeypatch, target, error):
    def wraps(_data, **_kwargs):
        raise error('malformed', 'struct.error: unpack requires a buffer')
    with_function(monkeypatch, target, wraps)
    with pytest.raises(fz.FuzzFinding, match='internal error'):
        fz.TARGETS[target](fz.seeds(target)[0])


def test_an_exception_in_the_at_parser_is_a_finding(monkeypatch):
    def broken(_data):
        raise IndexError('boom')
    with_function(monkeypatch, 'at', broken)
    with pytest.raises(fz.FuzzFinding, match='IndexError'):
        fz.check_at(b'AT*REF=1,0\r')


def test_a_stream_parser_that_raises_or_hoards_is_a_finding(monkeypatch):
    frame = fz.seeds('pave')[0]
    real_feed = fz.PaveStreamParser.feed

    def raising(self, chunk):
        raise fz.PaveError('bad_signature', 'the docstring says it never raises')
    monkeypatch.setattr(fz.PaveStreamParser, 'feed', raising)
    with pytest.raises(fz.FuzzFinding, match='feed raised'):
        fz.check_pave(frame)

    def hoarding(self, chunk):
        out = real_feed(self, chunk)
        self._buffer += bytes(fz.PAVE_MAX_PAYLOAD + 1)
        return out
    monkeypatch.setattr(fz.PaveStreamParser, 'feed', hoarding)
    with pytest.raises(fz.FuzzFinding, match='holds'):
        fz.check_pave(frame)


def test_main_keeps_corpus_and_crash_artifacts_under_build_fuzz(monkeypatch, tmp_path):
    calls = {}
    fake = types.SimpleNamespace(instrument_all=lambda: None,
                                 Setup=lambda args, check: calls.update(args=args, check=check),
                                 Fuzz=lambda: None)
    monkeypatch.setitem(sys.modules, 'atheris', fake)
    monkeypatch.setattr(fz, 'DEFAULT_WORK_DIR', tmp_path / 'build' / 'fuzz')
    assert fz.main(['at', '--seconds', '3']) == 0
    work = tmp_path / 'build' / 'fuzz' / 'at'
    assert f'-artifact_prefix={work}/' in calls['args'] and '-max_total_time=3' in calls['args']
    assert calls['args'][-1] == str(work / 'corpus') and calls['check'] is fz.check_at
    assert sorted(p.name for p in (work / 'corpus').iterdir()) == [
        f'seed_{i}' for i in range(len(fz.seeds('at')))]
    # and by default that folder is build/fuzz of the repository, which git ignores
    monkeypatch.undo()
    root = Path(__file__).resolve().parents[2]
    assert fz.DEFAULT_WORK_DIR == root / 'build' / 'fuzz'
    assert 'build/' in (root / '.gitignore').read_text().splitlines()


def test_main_without_atheris_says_how_to_install_it(monkeypatch, capsys):
    import builtins
    real_import = builtins.__import__

    def no_atheris(name, *args, **kwargs):
        if name == 'atheris':
            raise ImportError(name)
        return real_import(name, *args, **kwargs)
    monkeypatch.setattr(builtins, '__import__', no_atheris)
    assert fz.main(['navdata', '--seconds', '1']) == 2
    assert 'requirements-fuzz.txt' in capsys.readouterr().err
