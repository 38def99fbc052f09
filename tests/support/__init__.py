"""Helpers shared by the test suite (tests/ is on sys.path through tests/conftest.py).

- ``support.ros``: ``spin_until`` (spin an executor until an event, never a fixed sleep).
- ``support.clocks``: the fake steady clocks handed to nodes (``FakeSteadyClock``, ``FrozenSteadyClock``).
- ``support.compare``: comparisons of numbers written on another machine (``assert_numbers_close``).

docs/contributing.md ("Graph tests on a busy machine") says when to use which.
"""
