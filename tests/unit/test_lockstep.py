"""The simulator's lockstep protocol (collab_uav_sim.lockstep) on a fake wall clock.

A small harness plays the simulator node: it carries out each decision (publishes period 0,
re-sends, advances one period of 0.065 s with the decided commands) and reports its
publications back; the tests play the controllers and the camera pipeline. Each rule of the
module's table has a test that fails when the rule breaks.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from collab_uav_common.errors import ConfigError
from collab_uav_sim.lockstep import (ADVANCE, CAMERA_BACK, CAMERA_TIMEOUT, COMMAND_BACK,
                                     COMMAND_LOST, RESEND, START, WAIT, Lockstep, LockstepConfig,
                                     to_ns)

TS = 0.065
NAMES = ('front', 'rear')
FWD = np.array([0.2, 0.0, 0.0, 0.0])
LEFT = np.array([0.0, 0.3, 0.0, 0.0])


class Sim:
    """The node's side: a fake steady clock, sim time, and what it published and flew."""

    def __init__(self, names=NAMES, **config):
        config.setdefault('vehicles', NAMES)
        self.cfg = LockstepConfig(period_s=TS, **config)
        self.now = 100.0  # the steady clock does not start at zero
        self.t = 0.0
        self.ls = Lockstep(self.cfg, names, self.now)
        self.flown: list[tuple[float, dict]] = []  # (sim time of the step's start, commands)
        self.events = []
        self.resends = 0
        self.frame_stamps: list[int] = []

    @property
    def stamp(self) -> int:
        return to_ns(self.t)

    def do(self, decision):
        self.events += decision.events
        if decision.action == START:
            self.ls.published(self.now, self.t)
        elif decision.action == RESEND:
            self.resends += 1
            self.ls.published(self.now, self.t, resend=True)
        elif decision.action == ADVANCE:
            self.flown.append((round(self.t, 9), dict(decision.commands)))
            self.t += TS
            self.ls.published(self.now, self.t)
        return decision

    def tick(self, dt=0.02, ready=True):
        self.now += dt
        return self.do(self.ls.tick(self.now, lambda: ready))

    def wait(self, seconds, ready=True):
        """Tick every 20 ms for ``seconds``; return the decisions."""
        return [self.tick(ready=ready).action for _ in range(int(round(seconds / 0.02)))]

    def start(self):
        for _ in range(100):
            if self.tick().action == START:
                return
        raise AssertionError('never started')

    def command(self, vehicle, command=FWD, stamp=None):
        return self.do(self.ls.on_command(vehicle, self.stamp if stamp is None else stamp,
                                          command))

    def frame(self, stamp_ns):
        self.frame_stamps.append(stamp_ns)
        self.ls.on_frame_published(stamp_ns)

    def ack(self, stamp_ns):
        return self.do(self.ls.on_frame_done(stamp_ns))

    def period(self, answer=NAMES, command=FWD):
        """The controllers in ``answer`` answer the current period; return the last decision."""
        decision = None
        for name in answer:
            decision = self.command(name, command)
        return decision


# ------------------------------------------------------------------------------ start
def test_the_first_period_waits_for_the_graph_then_settle_time():
    sim = Sim()
    assert set(sim.wait(5.0, ready=False)) == {WAIT}  # participants missing: no start
    actions = sim.wait(0.48)
    assert START not in actions  # ready, but the data connections may not have matched yet
    assert sim.wait(0.06).count(START) == 1  # 0.5 s after the graph showed them
    assert sim.ls.started and sim.ls.period == 0


def test_without_the_participants_it_starts_after_the_startup_timeout():
    sim = Sim(startup_timeout_s=3.0)
    actions = sim.wait(2.98, ready=False)
    assert START not in actions
    assert sim.wait(0.04, ready=False) == [WAIT, START]


def test_readiness_is_not_asked_again_once_given():
    sim = Sim()
    calls = []

    def ready():
        calls.append(1)
        return True
    for _ in range(10):
        sim.now += 0.02
        sim.do(sim.ls.tick(sim.now, ready))
    assert len(calls) == 1


def test_commands_before_the_start_are_not_counted():
    sim = Sim()
    assert sim.command('front').action == WAIT
    assert sim.command('rear').action == WAIT
    assert sim.ls.pending == {'front': {}, 'rear': {}}
    sim.start()
    assert sim.period().action == ADVANCE


# ------------------------------------------------------------------------------ advancing
def test_it_advances_only_on_every_vehicles_command_for_the_period():
    sim = Sim()
    sim.start()
    for k in range(20):
        assert sim.command('front', FWD).action == WAIT
        assert sim.ls.waiting_for() == ['rear']
        assert sim.command('rear', LEFT).action == ADVANCE
    assert [t for t, _ in sim.flown] == [round(k * TS, 9) for k in range(20)]
    for _, commands in sim.flown:
        np.testing.assert_array_equal(commands['front'], FWD)
        np.testing.assert_array_equal(commands['rear'], LEFT)
    assert sim.ls.command_timeouts == {'front': 0, 'rear': 0} and sim.resends == 0


def test_a_command_for_another_period_does_not_count():
    sim = Sim()
    sim.start()
    sim.period()
    assert sim.command('front', stamp=sim.stamp - to_ns(TS)).action == WAIT  # the period before
    assert sim.command('front', stamp=sim.stamp + to_ns(TS)).action == WAIT  # one ahead
    assert sim.command('rear').action == WAIT
    assert sim.ls.waiting_for() == ['front']
    assert sim.command('front').action == ADVANCE


def test_the_first_command_for_a_period_is_the_one():
    """A controller's watchdog hover sent later with the same stamp must not replace it."""
    sim = Sim()
    sim.start()
    sim.command('front', FWD)
    sim.command('front', np.zeros(4))  # same stamp, later
    sim.command('rear', LEFT)
    np.testing.assert_array_equal(sim.flown[-1][1]['front'], FWD)


def test_commands_between_an_advance_and_the_next_publication_do_not_count():
    """One advance per period: a duplicate pair of commands for the period just flown, before
    the next period is out, must not step again."""
    sim = Sim()
    sim.start()
    sim.ls.on_command('front', sim.stamp, FWD)
    assert sim.ls.on_command('rear', sim.stamp, FWD).action == ADVANCE  # the node steps now
    assert sim.ls.on_command('front', sim.stamp, FWD).action == WAIT
    assert sim.ls.on_command('rear', sim.stamp, FWD).action == WAIT


def test_a_vehicle_outside_the_lockstep_is_not_waited_for():
    sim = Sim(names=('front', 'rear', 'third'))
    sim.start()
    assert sim.period().action == ADVANCE
    assert 'third' not in sim.flown[-1][1]


def test_no_lockstep_vehicles_advances_on_any_command_for_the_period():
    sim = Sim(vehicles=())
    sim.start()
    assert sim.command('front').action == ADVANCE
    assert sim.flown[-1][1] == {}


def test_unknown_vehicles_are_ignored():
    sim = Sim()
    sim.start()
    assert sim.command('middle').action == WAIT


# ------------------------------------------------------------------------------ re-sends
def test_a_period_is_re_sent_every_resend_period_while_waiting():
    sim = Sim(resend_period_s=0.25)
    sim.start()
    sim.command('front')
    actions = sim.wait(1.0)
    assert actions.count(RESEND) == 3  # at 0.26, 0.52, 0.78 s (1.04 s is past the wait)
    assert [i for i, a in enumerate(actions) if a == RESEND] == [12, 25, 38]
    assert sim.ls.resends == 3
    assert sim.command('rear').action == ADVANCE  # a re-send keeps the period and its commands


def test_no_re_send_while_commands_come_in_time():
    sim = Sim(resend_period_s=0.25)
    sim.start()
    for _ in range(30):
        sim.tick(0.1)  # each period takes 0.1 s of wall time
        sim.period()
    assert sim.resends == 0


# ------------------------------------------------------------------------------ timeouts
def test_period_0_waits_the_startup_timeout_then_starts_the_silent_vehicle_hovering():
    sim = Sim(startup_timeout_s=3.0, command_timeout_s=0.5)
    sim.start()
    sim.command('front')
    actions = sim.wait(2.98)
    assert ADVANCE not in actions  # not command_timeout_s: controllers start slowly
    sim.wait(0.04)
    assert sim.flown and sim.flown[0][0] == 0.0
    np.testing.assert_array_equal(sim.flown[0][1]['rear'], np.zeros(4))
    assert sim.ls.command_timeouts == {'front': 0, 'rear': 1}
    assert sim.ls.absent == set()  # still waited for in period 1
    assert not any(e.kind == COMMAND_LOST for e in sim.events)
    assert sim.command('front').action == WAIT


def test_a_later_timeout_loses_the_command_stream_and_the_lockstep_goes_on_without_it():
    sim = Sim(command_timeout_s=0.5)
    sim.start()
    for _ in range(5):
        sim.period()
    sim.command('front')
    actions = sim.wait(0.48)
    assert ADVANCE not in actions
    sim.wait(0.04)
    assert sim.ls.absent == {'rear'} and sim.ls.command_timeouts == {'front': 0, 'rear': 1}
    lost = [e for e in sim.events if e.kind == COMMAND_LOST]
    assert [(e.vehicle, e.timeout_s) for e in lost] == [('rear', 0.5)]
    for _ in range(10):  # from now on the front alone drives the lockstep
        assert sim.command('front').action == ADVANCE
    assert sim.ls.command_timeouts['rear'] == 1  # counted once, not per period


def test_an_absent_vehicle_is_not_counted_again_when_another_times_out():
    sim = Sim(command_timeout_s=0.5)
    sim.start()
    sim.period()
    sim.command('front')
    sim.wait(0.52)  # the rear is lost
    sim.command('front')
    sim.wait(0.52)  # then the front
    assert sim.ls.absent == {'front', 'rear'}
    assert sim.ls.command_timeouts == {'front': 1, 'rear': 1}


def test_an_absent_vehicle_flies_the_bridge_watchdog_then_hovers():
    """Its last command until 0.25 s of sim time after the last command that came in time
    (the AR.Drone bridge's watchdog, case 1/17), then all zero."""
    sim = Sim(command_timeout_s=0.5)
    sim.start()
    for _ in range(4):
        sim.command('front', FWD)
        sim.command('rear', LEFT)
    last_fresh = sim.flown[-1][0]
    sim.command('front', FWD)
    sim.wait(0.52)  # the rear is lost here
    for _ in range(8):
        sim.command('front', FWD)
    for t, commands in sim.flown[4:]:
        late = t - last_fresh
        expected = LEFT if late < 0.25 - 1e-9 else np.zeros(4)
        np.testing.assert_array_equal(commands['rear'], expected, err_msg=f't={t}')
    assert any(not np.any(c['rear']) for _, c in sim.flown)  # it did hover
    assert sum(np.array_equal(c['rear'], LEFT) for _, c in sim.flown[4:]) == 3  # 0.065..0.195 s


def test_an_absent_vehicle_rejoins_with_a_command_for_a_recent_period():
    sim = Sim(command_timeout_s=0.5)
    sim.start()
    sim.period()
    sim.command('front')
    sim.wait(0.52)
    for _ in range(5):
        sim.command('front')
    assert sim.ls.absent == {'rear'}
    # an answer to the period before (it comes a period late): back in the lockstep
    assert sim.command('rear', LEFT, stamp=sim.stamp - to_ns(TS)).action == WAIT
    assert sim.ls.absent == set()
    assert [e.kind for e in sim.events][-1] == COMMAND_BACK
    assert sim.command('front').action == WAIT  # waited for again
    assert sim.command('rear', LEFT).action == ADVANCE
    np.testing.assert_array_equal(sim.flown[-1][1]['rear'], LEFT)


def test_a_rejoining_vehicle_flies_its_late_command_if_it_is_lost_again():
    sim = Sim(command_timeout_s=0.5)
    sim.start()
    sim.period()
    sim.command('front')
    sim.wait(0.52)
    sim.command('front')
    sim.command('rear', LEFT, stamp=sim.stamp - to_ns(TS))  # back, with a late command
    sim.command('front')
    sim.wait(0.52)  # and lost again: the bridge watchdog flies that late command
    np.testing.assert_array_equal(sim.flown[-1][1]['rear'], LEFT)
    assert sim.ls.command_timeouts['rear'] == 2


def test_a_stale_command_does_not_rejoin():
    sim = Sim(command_timeout_s=0.5)
    sim.start()
    sim.period()
    sim.command('front')
    sim.wait(0.52)
    for _ in range(5):
        sim.command('front')
    assert sim.command('rear', stamp=sim.stamp - 3 * to_ns(TS)).action == WAIT
    assert sim.command('rear', stamp=sim.stamp + to_ns(TS)).action == WAIT  # from the future
    assert sim.ls.absent == {'rear'}
    assert sim.command('front').action == ADVANCE


# ------------------------------------------------------------------------------ camera
def camera_sim(**config):
    sim = Sim(camera_sync=True, **config)
    sim.frame(0)  # the frame exposed at t = 0 goes out with period 0
    sim.start()
    return sim


def test_a_camera_period_waits_for_the_acknowledgement_of_the_frames_published():
    sim = camera_sim()
    assert sim.period().action == WAIT  # both commands, frame 0 unanswered
    assert sim.ack(0).action == ADVANCE
    sim.frame(to_ns(0.0333))
    sim.frame(to_ns(0.0667))
    sim.period()
    assert sim.ack(to_ns(0.0333)).action == WAIT  # an older frame is not enough
    assert sim.ack(to_ns(0.0667)).action == ADVANCE
    assert sim.ls.camera_ack_timeouts == 0


def test_acknowledgements_out_of_order_keep_the_newest():
    sim = camera_sim()
    sim.ack(0)
    sim.period()
    sim.frame(to_ns(0.0333))
    sim.frame(to_ns(0.0667))
    sim.ack(to_ns(0.0667))
    sim.ack(to_ns(0.0333))  # an older one arriving late
    assert sim.period().action == ADVANCE


def test_an_acknowledgement_before_the_commands_counts():
    sim = camera_sim()
    assert sim.ack(0).action == WAIT
    assert sim.period().action == ADVANCE


def test_an_acknowledgement_while_not_accepting_is_remembered():
    sim = Sim(camera_sync=True)
    sim.frame(0)
    assert sim.ack(0).action == WAIT  # before the start
    sim.start()
    assert sim.period().action == ADVANCE


def test_without_camera_sync_frames_are_not_waited_for():
    sim = Sim()
    sim.frame(0)
    sim.start()
    assert sim.period().action == ADVANCE


def test_a_silent_camera_pipeline_is_waited_for_once_then_not_until_it_answers():
    sim = camera_sim(camera_ack_timeout_s=0.3, command_timeout_s=2.0)
    sim.ack(0)
    sim.period()
    sim.frame(to_ns(0.05))  # never answered
    sim.period()
    actions = sim.wait(0.28)
    assert ADVANCE not in actions
    sim.wait(0.04)
    assert sim.ls.camera_absent and sim.ls.camera_ack_timeouts == 1
    timeouts = [e for e in sim.events if e.kind == CAMERA_TIMEOUT]
    assert [(e.frame_ns, e.timeout_s) for e in timeouts] == [(to_ns(0.05), 0.3)]
    sim.frame(to_ns(0.1))
    assert sim.period().action == ADVANCE  # not waited for while absent
    assert sim.ack(to_ns(0.04)).action == WAIT  # a frame from before its silence: still absent
    assert sim.ls.camera_absent
    assert sim.ack(to_ns(0.05)).action == WAIT  # the frame it left unanswered: back
    assert not sim.ls.camera_absent and sim.events[-1].kind == CAMERA_BACK
    sim.frame(to_ns(0.2))
    assert sim.period().action == WAIT  # waited for again
    assert sim.ack(to_ns(0.2)).action == ADVANCE
    assert sim.ls.camera_ack_timeouts == 1


def test_in_period_0_the_camera_is_waited_for_up_to_the_startup_timeout():
    sim = camera_sim(camera_ack_timeout_s=0.3, startup_timeout_s=3.0)
    sim.period()
    assert ADVANCE not in sim.wait(2.98)  # the camera node starts slowly
    sim.wait(0.04)
    assert sim.flown and sim.ls.camera_ack_timeouts == 1
    assert [e.timeout_s for e in sim.events if e.kind == CAMERA_TIMEOUT] == [3.0]


def test_a_command_timeout_with_frames_unanswered_times_out_the_camera_too():
    sim = camera_sim(camera_ack_timeout_s=5.0, command_timeout_s=0.5)
    sim.ack(0)
    sim.period()
    sim.frame(to_ns(0.05))
    sim.command('front')
    sim.wait(0.52)
    assert sim.ls.absent == {'rear'} and sim.ls.camera_absent
    assert len(sim.flown) == 2


# ------------------------------------------------------------------------------ configuration
def test_an_unknown_lockstep_vehicle_is_a_config_error():
    with pytest.raises(ConfigError, match="'lockstep_vehicles'.*'middle'"):
        Sim(vehicles=('front', 'middle'))


@pytest.mark.parametrize('key', ['command_timeout_s', 'startup_timeout_s', 'resend_period_s',
                                 'camera_ack_timeout_s', 'period_s'])
@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf])
def test_a_timeout_that_is_not_a_positive_number_is_a_config_error(key, value):
    values = {'vehicles': NAMES, 'period_s': TS, key: value}
    with pytest.raises(ConfigError, match=key):
        LockstepConfig(**values)
