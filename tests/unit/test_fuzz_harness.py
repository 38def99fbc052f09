"""The atheris harness of ``make fuzz`` (tests/fuzz/fuzz_codecs.py), without atheris: its checks
pass valid and garbage inputs and report a codec that breaks its contract (negative controls)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    'fuzz_codecs', Path(__file__).resolve().parents[1] / 'fuzz' / 'fuzz_codecs.py')
fz = importlib.util.module_from_spec(_spec)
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


def test_an_untyped_exception_in_the_navdata_decoder_is_a_finding(monkeypatch):
    def broken(_data):
        raise KeyError('oops')
    monkeypatch.setattr(fz.nd, 'decode_navdata', broken)
    with pytest.raises(fz.FuzzFinding, match='KeyError'):
        fz.check_navdata(fz.seeds('navdata')[0])


def test_an_unknown_error_reason_is_a_finding(monkeypatch):
    def new_reason(_data):
        raise fz.NavdataError('something_new', 'a reason nobody listed')
    monkeypatch.setattr(fz.nd, 'decode_navdata', new_reason)
    with pytest.raises(fz.FuzzFinding, match='something_new'):
        fz.check_navdata(b'\x88\x77\x66\x55')


def test_an_exception_in_the_at_parser_is_a_finding(monkeypatch):
    def broken(_data):
        raise IndexError('boom')
    monkeypatch.setattr(fz, 'parse_at_datagram', broken)
    with pytest.raises(fz.FuzzFinding, match='IndexError'):
        fz.check_at(b'AT*REF=1,0\r')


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
