"""Exit statuses of a graph's processes, as tests accept them."""
from __future__ import annotations

import warnings

from collab_uav_common.ros.entry import TEARDOWN_OVERRUN_STATUS, describe_status


def assert_clean_exits(codes: dict[str, int], expect: dict[str, int] | None = None) -> None:
    """Every process ended cleanly (0), or as ``expect`` says (e.g. ``{'rear_controller': -9}``).

    A teardown overrun in the middleware (TEARDOWN_OVERRUN_STATUS: the node's work had ended
    cleanly, then Fast DDS's participant deletion hung past the node's budget) is not a crash of
    ours and passes, but it is never silent: a warning names the processes (pytest's summary).
    """
    expect = expect or {}
    assert codes, 'no process was stopped'
    bad = {n: describe_status(c) for n, c in codes.items()
           if c != expect.get(n, 0) and not (n not in expect and c == TEARDOWN_OVERRUN_STATUS)}
    assert not bad, f'processes that did not end as expected: {bad} (all: {codes})'
    overruns = sorted(n for n, c in codes.items() if n not in expect
                      and c == TEARDOWN_OVERRUN_STATUS)
    if overruns:
        warnings.warn(f'teardown overrun in the middleware (work ended cleanly, then the teardown '
                      f'hung past its budget): {", ".join(overruns)}', stacklevel=2)
