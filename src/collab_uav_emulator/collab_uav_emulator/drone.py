"""The drone side of the AR.Drone 2.0 protocol, for one emulated drone: a state machine driven by
explicit time (pure).

:class:`EmulatedDrone` is what a real AR.Drone 2.0 does with the datagrams it receives, as far as
the reference describes it (``docs/reference/ardrone_protocol.md`` §2–§3, §8):

* AT commands (UDP 5556) are parsed with the drone's rules: CR, LF or CRLF terminators, malformed
  commands ignored, sequence numbers accepted when greater than the last, equal to 1, or after
  more than 2 s of silence (:class:`~ardrone_bridge.at_commands.AtSequenceFilter`).
* REF: bit 9 is the take-off level (take off on 0 → 1 while landed, land on 1 → 0 while
  airborne); bit 8's rising edge toggles emergency (on the ground: the simulator's reset; in the
  air: the motors would be cut — the emulator lands and reports the emergency bit, it does not
  drop the UAV). PCMD / PCMD_MAG: the motion command (flag 0 = hover). CONFIG: stored, sets the
  ACK bit 6; ``general:navdata_demo`` leaves bootstrap; ``control:*`` limits rescale the
  commands. CTRL 5 clears bit 6; COMWDG clears bit 30.
* Watchdogs: no AT traffic for 50 ms → state bit 30 (COM_WATCHDOG) until a COMWDG; no PCMD for
  250 ms while flying → hover (HOVERING / LOST_COM); no traffic for 2 s → COM_LOST (bit 13), land,
  sequence counter reset, navdata stream stopped until a new trigger.
* Navdata (UDP 5554): after a trigger datagram, bootstrap packets (header + checksum, bit 11) until
  ``general:navdata_demo`` is set, then demo packets (≈ 15 Hz; the options of
  ``general:navdata_options``, default demo + vision_detect = 500 bytes) or full packets (every
  option, ≈ 200 Hz), sequence +1 per packet, checksum = byte sum. Every change of the state word
  or ``ctrl_state`` is logged with its send time (:attr:`EmulatedDrone.state_log`).
* A third party (reliability case #23): :meth:`EmulatedDrone.inject_third_party` makes the drone
  take off, land, toggle emergency or take a CONFIG that the bridge did not send, as a
  SkyJack-style client sending ``AT*REF=1,…`` would.
* A WiFi or navdata loss (reliability case #19): :meth:`EmulatedDrone.pause_navdata` stops the
  navdata stream for a while (optionally the AT direction too: a WiFi outage), and
  :meth:`EmulatedDrone.slow_navdata` lets only a few packets per second through (a NetworkManager
  scan); the windows (:attr:`EmulatedDrone.link_faults`), every sent navdata packet
  (:attr:`EmulatedDrone.navdata_log`) and every received trigger
  (:attr:`EmulatedDrone.trigger_log`) are recorded on the steady clock.

The simulated measurements (REP 103, SI) enter through :meth:`EmulatedDrone.observe` and are turned
into the drone's units with the inverse functions of :mod:`ardrone_bridge.frames`, the module the
bridge uses the other way, so the two sides cannot disagree.

Pure: time is the ``now`` [s, steady clock] that its callers pass in. Imports numpy, the
codecs of ``ardrone_bridge`` (``at_commands``, ``navdata``, ``frames``, ``errors``; they keep their
own locks), :mod:`collab_uav_emulator.faults` and :mod:`collab_uav_emulator.errors`: no sockets,
no threads, no clock of its own, no rclpy. Datagrams reach it through
:class:`~collab_uav_emulator.wire.EmulatorWire`, the simulator through
:class:`~collab_uav_emulator.runner.EmulatorRunner`.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

import numpy as np
from ardrone_bridge.at_commands import (
    AtSequenceFilter,
    Comwdg,
    Config,
    Ctrl,
    Pcmd,
    Ref,
    parse_at_datagram,
)
from ardrone_bridge.errors import AtCommandError, BridgeProtocolError
from ardrone_bridge.navdata import (
    DEFAULT_DEMO_OPTION_MASK,
    FULL_OPTION_MASK,
    OPTION_CLASSES,
    AltitudeOption,
    ControlState,
    DemoOption,
    DroneState,
    GpsOption,
    NavdataPacket,
    PhysMeasuresOption,
    RawMeasuresOption,
    TimeOption,
    WifiOption,
    encode_navdata,
)

from ardrone_bridge import frames
from collab_uav_emulator.errors import EmulatorError
from collab_uav_emulator.faults import FaultConfig, FaultInjector

__all__ = ['HOVERING_LOST_COM', 'EmulatorDroneConfig', 'DroneControl', 'EmulatedDrone',
           'AtRecord', 'NavdataStateRecord', 'ThirdPartyInjection', 'THIRD_PARTY_KINDS',
           'LinkFault']

# HOVERING minor state "LOST_COM" (control_states.h, reference §3.6).
HOVERING_LOST_COM = 8
_AIRBORNE = ('taking_off', 'hovering', 'flying', 'landing')


@dataclass(frozen=True)
class EmulatorDroneConfig:
    """One emulated drone.

    Args:
        name: the simulated UAV it flies (``front``, ``rear``).
        ip: its loopback address (127.0.0.2, 127.0.0.3 ...).
        sim_limits: the limits the simulator's inner loop scales its commands with.
        demo_rate_hz, full_rate_hz: navdata rates (15, 200; reference §3.1).
        com_watchdog_s: silence that sets bit 30 (0.05).
        hover_timeout_s: PCMD silence that makes a flying drone hover (0.25).
        link_loss_s: silence that loses the link and lands (2.0).
        navdata_faults, at_faults: faults on the navdata stream out / the AT stream in.
    """

    name: str
    ip: str = '127.0.0.2'
    sim_limits: frames.VehicleLimits = field(default_factory=frames.VehicleLimits)
    demo_rate_hz: float = 15.0
    full_rate_hz: float = 200.0
    com_watchdog_s: float = 0.05
    hover_timeout_s: float = 0.25
    link_loss_s: float = 2.0
    navdata_faults: FaultConfig = field(default_factory=FaultConfig)
    at_faults: FaultConfig = field(default_factory=FaultConfig)

    def __post_init__(self) -> None:
        for name in ('demo_rate_hz', 'full_rate_hz', 'com_watchdog_s', 'hover_timeout_s',
                     'link_loss_s'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise EmulatorError(f'{name}={value!r} must be positive')


@dataclass
class DroneControl:
    """What the emulated drone asks of the simulator this period.

    Attributes:
        command: cmd_vel fractions [linear.x, linear.y, linear.z, angular.z] for the sim's UAV.
        actions: simulator calls to make first, in order: ``takeoff``, ``land``, ``reset``.
    """

    command: np.ndarray
    actions: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class AtRecord:
    """One received AT command: receive time [s], sequence, command, executed or ignored."""

    t: float
    seq: int
    command: object
    accepted: bool


@dataclass(frozen=True)
class NavdataStateRecord:
    """A navdata packet whose state word or ctrl_state differs from the previous packet's.

    Attributes:
        t: steady-clock time the packet was built for sending [s] (the wire sends it at once,
            unless a navdata delay fault holds it).
        sequence: its navdata sequence number.
        state_word: the 32-bit state word.
        ctrl_state: ``demo.ctrl_state`` (major << 16 | minor); None in bootstrap.
    """

    t: float
    sequence: int
    state_word: int
    ctrl_state: int | None


#: What :meth:`EmulatedDrone.inject_third_party` can do, and the datagram a third party would send
#: for it (sequence number 1 is always accepted, reference §2.2; SkyJack / node-ar-drone values).
THIRD_PARTY_KINDS: dict[str, bytes] = {
    'takeoff': b'AT*REF=1,290718208\r',
    'land': b'AT*REF=1,290717696\r',
    'emergency': b'AT*REF=1,290717952\r',
    'config': b'AT*CONFIG=1,"network:owner_mac","00:00:00:00:00:00"\r',
}


@dataclass(frozen=True)
class ThirdPartyInjection:
    """One injected command: time [s], kind, datagram, how long the REF level was held."""

    t: float
    kind: str
    datagram: bytes
    hold_s: float


@dataclass(frozen=True)
class LinkFault:
    """A window of a degraded link to the bridge (reliability case #19), steady clock [s].

    Attributes:
        start, end: the window ``start <= now < end``.
        navdata_rate_hz: navdata packets per second that still get through (0: none); the others
            are lost on the air — the drone numbers and schedules them as usual, so the sequence
            jumps past them.
        drop_at: the bridge → drone direction is cut too (a WiFi outage): AT datagrams and
            navdata triggers received in the window are lost (:attr:`EmulatedDrone.at_lost_log`).
    """

    start: float
    end: float
    navdata_rate_hz: float
    drop_at: bool


class EmulatedDrone:
    """The drone side of the protocol for one UAV (time ``now`` in seconds, steady clock)."""

    def __init__(self, config: EmulatorDroneConfig) -> None:
        self.config = config
        self.limits = frames.VehicleLimits()  # the drone's firmware defaults until CONFIG
        self.seq_filter = AtSequenceFilter(reset_after_s=config.link_loss_s)
        self.at_faults = FaultInjector(config.at_faults)
        self.navdata_faults = FaultInjector(config.navdata_faults)
        self.settings: dict[str, str] = {}
        self.client: tuple[str, int] | None = None
        self.navdata_demo: bool | None = None  # None = bootstrap (no navdata_demo set yet)
        self.navdata_options = DEFAULT_DEMO_OPTION_MASK
        self.command_ack = False
        self.com_watchdog = True  # no client yet
        self.com_lost = False
        self.emergency_flag = False
        self.lost_com_hover = False
        self.last_at_at: float | None = None
        self._loss_handled_for: float | None = None
        self.pcmd: Pcmd = Pcmd.hover()
        self.pcmd_at: float | None = None
        self._ref_level: bool | None = None
        self._ref_emergency = False
        self.user_emergency = False  # the emergency came from a REF bit 8 (state bit 16)
        self._held_level: bool | None = None  # a third party's REF level, until _held_until
        self._held_until = -math.inf
        self.injections: list[ThirdPartyInjection] = []
        self.state_log: collections.deque[NavdataStateRecord] = collections.deque(maxlen=10_000)
        self._pending_actions: list[str] = []
        self.navdata_sequence = 0
        self._next_navdata_at: float | None = None
        self.flight_state = 'landed'
        self.latest: dict[str, dict] = {}
        self.record: list[AtRecord] = []
        self.record_limit = 200_000
        self.counts: dict[str, int] = {'at_datagrams': 0, 'at_malformed': 0, 'at_ignored': 0,
                                       'navdata_sent': 0, 'triggers': 0, 'link_losses': 0,
                                       'hover_lost_com': 0, 'navdata_lost_link_fault': 0,
                                       'at_lost_link_fault': 0, 'triggers_lost_link_fault': 0}
        # Reliability case #19: link fault windows and what the bridge's reaction is read from
        self.link_faults: list[LinkFault] = []
        self._slow_next_at = -math.inf  # next packet a slow-navdata window lets through
        #: (send time [s], sequence) of every navdata packet put on the wire
        self.navdata_log: collections.deque[tuple[float, int]] = collections.deque(
            maxlen=100_000)
        #: receive time [s] of every navdata trigger that reached the drone
        self.trigger_log: collections.deque[float] = collections.deque(maxlen=10_000)
        #: receive time [s] of every AT datagram lost to a WiFi outage (``drop_at``)
        self.at_lost_log: collections.deque[float] = collections.deque(maxlen=100_000)
        self.boot_time: float | None = None

    # ------------------------------------------------------------------ AT commands in
    def receive_at(self, data: bytes, now: float) -> None:
        """A datagram arrived on UDP 5556 at ``now`` [s] (faults on the AT stream applied here:
        a delayed copy is applied at once, the emulator does not reorder its input)."""
        fault = self.link_fault(now)
        if fault is not None and fault.drop_at:
            self.counts['at_lost_link_fault'] += 1
            self.at_lost_log.append(now)
            return
        for _, copy in self.at_faults.apply(bytes(data)):
            self._receive_at(copy, now)

    def _receive_at(self, data: bytes, now: float) -> None:
        self.counts['at_datagrams'] += 1
        try:
            datagram = parse_at_datagram(data)
        except AtCommandError:
            self.counts['at_malformed'] += 1
            return
        self.counts['at_malformed'] += len(datagram.errors)
        if datagram.frames:
            self.last_at_at = now
        for frame in datagram.frames:
            accepted = self.seq_filter.accept(frame.seq, now)
            if len(self.record) < self.record_limit:
                self.record.append(AtRecord(now, frame.seq, frame.command, accepted))
            if not accepted:
                self.counts['at_ignored'] += 1
                continue
            self._execute(frame.command, now)

    def _execute(self, command: object, now: float) -> None:
        if isinstance(command, Ref):
            self._on_ref(command, now)
        elif isinstance(command, Pcmd):  # PcmdMag is a Pcmd
            self.pcmd = command
            self.pcmd_at = now
        elif isinstance(command, Config):
            self._on_config(command)
        elif isinstance(command, Ctrl):
            if command.mode == 5:
                self.command_ack = False
        elif isinstance(command, Comwdg):
            self.com_watchdog = False

    def _on_ref(self, ref: Ref, now: float) -> None:
        level = ref.takeoff_requested
        if now < self._held_until and self._held_level is not None:
            level = self._held_level  # a third party holds the take-off level (see inject)
        airborne = self.flight_state in _AIRBORNE
        if self._ref_level is None or level != self._ref_level:
            if level and self.flight_state == 'landed' and not self.emergency_flag:
                self._pending_actions.append('takeoff')
            elif not level and airborne:
                self._pending_actions.append('land')
        self._ref_level = level
        if ref.emergency_requested and not self._ref_emergency:
            if airborne:
                # Motors cut on a real drone; the emulator lands instead and flags the emergency.
                self.emergency_flag = True
                self.user_emergency = True
                self._pending_actions.append('land')
            else:
                self._pending_actions.append('reset')
                # on the ground the edge toggles: into an emergency of the user's, or out of one
                self.user_emergency = not (self.emergency_flag or
                                           self.flight_state == 'emergency')
        self._ref_emergency = ref.emergency_requested

    def _on_config(self, config: Config) -> None:
        self.settings[config.key] = config.value
        value = config.value.strip().upper()
        if config.key == 'general:navdata_demo':
            self.navdata_demo = value == 'TRUE'
        elif config.key == 'general:navdata_options':
            try:
                self.navdata_options = int(config.value) & FULL_OPTION_MASK
            except ValueError:
                pass
        elif config.key.startswith('control:'):
            self._apply_limits()
        self.command_ack = True

    def _apply_limits(self) -> None:
        s = self.settings
        try:
            self.limits = frames.VehicleLimits.from_drone_config(
                float(s.get('control:euler_angle_max', self.limits.euler_angle_max_rad)),
                float(s.get('control:control_vz_max', self.limits.control_vz_max_mps * 1000.0)),
                float(s.get('control:control_yaw', self.limits.control_yaw_radps)))
        except (ValueError, BridgeProtocolError):
            pass  # the real drone keeps its previous value for an unusable one

    # ------------------------------------------------------------------ navdata trigger
    def receive_trigger(self, data: bytes, source: tuple[str, int], now: float) -> None:
        """A datagram on UDP 5554: navdata goes to its source from now on (reference §3.1)."""
        fault = self.link_fault(now)
        if fault is not None and fault.drop_at:
            self.counts['triggers_lost_link_fault'] += 1
            return
        self.counts['triggers'] += 1
        self.trigger_log.append(now)
        if self.client != tuple(source) or self._next_navdata_at is None:
            self._next_navdata_at = now
        self.client = (str(source[0]), int(source[1]))
        self.com_lost = False
        if self.boot_time is None:
            self.boot_time = now

    # ------------------------------------------------------------------ a third party
    def inject_third_party(self, kind: str, now: float, hold_s: float = 0.0) -> bytes:
        """Execute a command the bridge did not send, as another client on the drone's open
        WiFi would (reliability case #23): :data:`THIRD_PARTY_KINDS` ``takeoff``, ``land``,
        ``emergency`` (REF bit 8) or ``config`` (``network:owner_mac``, sets the ACK bit 6).

        The datagram goes through the drone's own parser and sequence filter (its number 1 is
        always accepted and restarts the counter; the bridge's next, higher numbers still pass).
        ``hold_s`` > 0 models a hijacker that keeps sending its REF take-off level every 30 ms
        (SkyJack de-authenticates the legitimate client first): for that long the bridge's REF
        bit 9 is overridden by the injected level. With 0, the bridge's next REF is a new level
        edge (an injected take-off is then undone within a tick, too fast for 15 Hz navdata).

        Call it with the wire's lock held. Returns the datagram.
        """
        if kind not in THIRD_PARTY_KINDS:
            raise EmulatorError(f'third-party kind {kind!r} is not one of '
                                f'{", ".join(THIRD_PARTY_KINDS)}')
        if not (isinstance(hold_s, (int, float)) and 0.0 <= hold_s <= 60.0):
            raise EmulatorError(f'hold_s={hold_s!r} must be in [0, 60] s')
        datagram = THIRD_PARTY_KINDS[kind]
        if hold_s > 0 and kind in ('takeoff', 'land'):
            self._held_level = kind == 'takeoff'
            self._held_until = now + hold_s
        self.injections.append(ThirdPartyInjection(now, kind, datagram, float(hold_s)))
        self._receive_at(datagram, now)  # not through at_faults: it is not the bridge's link
        return datagram

    # ------------------------------------------------------------------ a degraded link (#19)
    def pause_navdata(self, now: float, duration_s: float, drop_at: bool = False) -> LinkFault:
        """Lose every navdata packet for ``duration_s`` [s] from ``now`` [s, steady clock]: the
        drone keeps flying and numbering its packets, none reaches the bridge (reliability case
        #19). ``drop_at``: the AT direction is cut too (a WiFi outage): the drone hears no
        command, so its own watchdogs run (bit 30 after 50 ms, LOST_COM hover after 250 ms, the
        link-loss landing after 2 s). Call it with the wire's lock held."""
        return self._add_link_fault(now, duration_s, 0.0, bool(drop_at))

    def slow_navdata(self, now: float, duration_s: float, rate_hz: float) -> LinkFault:
        """Let only ``rate_hz`` navdata packets per second through for ``duration_s`` [s] from
        ``now`` [s] (a NetworkManager scan: 200 Hz → 5 Hz); the rest are lost on the air. Call
        it with the wire's lock held."""
        if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
            raise EmulatorError(f'rate_hz={rate_hz!r} must be a positive number of packets/s '
                                '(0: use pause_navdata)')
        return self._add_link_fault(now, duration_s, float(rate_hz), False)

    def _add_link_fault(self, now: float, duration_s: float, rate_hz: float,
                        drop_at: bool) -> LinkFault:
        if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s)
                and 0.0 < duration_s <= 600.0):
            raise EmulatorError(f'duration_s={duration_s!r} must be in (0, 600] s')
        fault = LinkFault(float(now), float(now) + float(duration_s), rate_hz, drop_at)
        self.link_faults.append(fault)
        # a slow window lets its first packet through one period after it starts
        self._slow_next_at = fault.start + (1.0 / rate_hz if rate_hz > 0 else 0.0)
        return fault

    def link_fault(self, now: float) -> LinkFault | None:
        """The link fault window active at ``now`` (the latest one added wins), or None."""
        for fault in reversed(self.link_faults):
            if fault.start <= now < fault.end:
                return fault
        return None

    def _lost_to_link_fault(self, now: float) -> bool:
        """Does a link fault window lose the navdata packet due at ``now``?"""
        fault = self.link_fault(now)
        if fault is None:
            return False
        if fault.navdata_rate_hz <= 0 or now < self._slow_next_at:
            return True
        # one packet through per period, on an absolute schedule (no drift below the rate)
        period = 1.0 / fault.navdata_rate_hz
        behind = now - self._slow_next_at >= period
        self._slow_next_at = now + period if behind else self._slow_next_at + period
        return False

    # ------------------------------------------------------------------ per period
    def control(self, now: float, flight_state: str) -> DroneControl:
        """Watchdogs and the command for the simulator; ``flight_state`` is the sim's state of
        this UAV (landed, taking_off, hovering, flying, landing, emergency)."""
        self.flight_state = flight_state
        c = self.config
        actions, self._pending_actions = self._pending_actions, []
        silence = math.inf if self.last_at_at is None else now - self.last_at_at
        if silence > c.com_watchdog_s:
            self.com_watchdog = True
        if (self.last_at_at is not None and silence > c.link_loss_s
                and self._loss_handled_for != self.last_at_at):
            self._loss_handled_for = self.last_at_at  # once per silence, even after a trigger
            self.com_lost = True
            self.counts['link_losses'] += 1
            self.seq_filter.reset()
            self.client = None  # stop streaming until a new trigger
            self._next_navdata_at = None
            self._ref_level = None
            if flight_state in _AIRBORNE:
                actions.append('land')
        if flight_state == 'landed' and self.emergency_flag and 'reset' in actions:
            self.emergency_flag = False
            self.user_emergency = False
            actions.remove('reset')  # leave the in-flight emergency: back to normal on the ground
        command = np.zeros(4)
        pcmd_age = math.inf if self.pcmd_at is None else now - self.pcmd_at
        lost = pcmd_age > c.hover_timeout_s
        if flight_state in ('hovering', 'flying'):
            if lost and not self.lost_com_hover:
                self.counts['hover_lost_com'] += 1
            self.lost_com_hover = lost
            if not lost and not self.pcmd.is_hover:
                setpoints = frames.pcmd_to_setpoints(self.pcmd, self.limits)
                fractions = frames.setpoints_to_cmd_vel(
                    setpoints.roll_rad, setpoints.pitch_rad, setpoints.climb_rate_mps,
                    setpoints.yaw_rate_radps, c.sim_limits)
                command = np.array([fractions.linear_x, fractions.linear_y, fractions.linear_z,
                                    fractions.angular_z])
        else:
            self.lost_com_hover = False
        return DroneControl(command, actions)

    def observe(self, sensor: str, data: dict) -> None:
        """The latest simulated measurement of ``sensor`` (imu, velocity, sonar_height, battery;
        data as :class:`collab_uav_sim.sensors.SensorSample`, REP 103 / SI)."""
        self.latest[sensor] = data

    # ------------------------------------------------------------------ navdata out
    @property
    def navdata_period_s(self) -> float:
        if self.navdata_demo is False:
            return 1.0 / self.config.full_rate_hz
        return 1.0 / self.config.demo_rate_hz

    def navdata_due(self, now: float) -> list[tuple[float, bytes]]:
        """Navdata packets to send to :attr:`client` at ``now``: ``[(delay_s, bytes)]``."""
        if self.client is None or self._next_navdata_at is None or now < self._next_navdata_at:
            return []
        period = self.navdata_period_s
        self._next_navdata_at += period
        if self._next_navdata_at < now - period:  # stalled: do not burst
            self._next_navdata_at = now + period
        if self.link_faults and self._lost_to_link_fault(now):
            # sent into a dead link: numbered like any packet, never seen by the bridge
            self.navdata_sequence = (self.navdata_sequence + 1) & 0xFFFFFFFF
            self.counts['navdata_lost_link_fault'] += 1
            return []
        built = self.navdata_packet(now)
        demo = built.demo
        word, ctrl = built.state.to_word(), None if demo is None else int(demo.ctrl_state)
        last = self.state_log[-1] if self.state_log else None
        if last is None or (last.state_word, last.ctrl_state) != (word, ctrl):
            self.state_log.append(NavdataStateRecord(now, built.sequence, word, ctrl))
        packet = encode_navdata(built)
        self.counts['navdata_sent'] += 1
        self.navdata_log.append((now, built.sequence))
        return self.navdata_faults.apply(packet)

    def state_word(self) -> DroneState:
        """The navdata state bits now."""
        bootstrap = self.navdata_demo is None
        airborne = self.flight_state in _AIRBORNE
        battery = self.latest.get('battery', {}).get('percent', 100.0)
        emergency = self.emergency_flag or self.flight_state == 'emergency'
        # Whose emergency: a REF bit 8 sets USER_EL (bit 16); the simulator's own (a crash
        # tilt or a hard landing) shows as angles out of range (bit 19), as a real crash does.
        user = emergency and self.user_emergency
        return DroneState(
            fly=airborne, video=True, vision=True, altitude=True, command_ack=self.command_ack,
            camera=True, navdata_demo=bool(self.navdata_demo), navdata_bootstrap=bootstrap,
            com_lost=self.com_lost, vbat_low=battery < 20.0, pic_version_ok=True,
            atcodec_thread_on=True, navdata_thread_on=True, video_thread_on=True,
            acq_thread_on=True, com_watchdog=self.com_watchdog, emergency=emergency,
            user_emergency_landing=user, angles_out_of_range=emergency and not user)

    def control_state_word(self) -> int:
        """demo.ctrl_state: major << 16 | minor (reference §3.6)."""
        major = {'landed': ControlState.LANDED, 'taking_off': ControlState.TRANS_TAKEOFF,
                 'hovering': ControlState.HOVERING, 'flying': ControlState.FLYING,
                 'landing': ControlState.TRANS_LANDING,
                 'emergency': ControlState.DEFAULT}.get(self.flight_state, ControlState.DEFAULT)
        minor = HOVERING_LOST_COM if (self.lost_com_hover and major in (
            ControlState.HOVERING, ControlState.FLYING)) else 0
        if minor:
            major = ControlState.HOVERING
        return int(major) << 16 | minor

    def navdata_packet(self, now: float) -> NavdataPacket:
        """The packet the drone would send now (bootstrap, demo or full)."""
        self.navdata_sequence = (self.navdata_sequence + 1) & 0xFFFFFFFF
        state = self.state_word()
        if self.navdata_demo is None:
            return NavdataPacket(state, self.navdata_sequence, 0, ())
        mask = FULL_OPTION_MASK if self.navdata_demo is False else self.navdata_options
        built = self._measured_options(now)
        options = []
        for cls in OPTION_CLASSES:
            if cls is GpsOption or not mask >> cls.TAG & 1:
                continue
            options.append(built.get(cls.TAG) or cls())
        return NavdataPacket(state, self.navdata_sequence, 1, tuple(options))

    def _measured_options(self, now: float) -> dict[int, object]:
        imu = self.latest.get('imu')
        vel = self.latest.get('velocity')
        sonar = self.latest.get('sonar_height')
        battery = self.latest.get('battery', {'percent': 100.0, 'voltage': 12.6})
        airborne = self.flight_state in _AIRBORNE
        theta = phi = psi = 0.0
        if imu is not None:
            roll, pitch, yaw = (float(v) for v in imu['rpy'])
            theta, phi, psi = frames.flu_attitude_to_navdata(roll, pitch, yaw)
        vx = vy = vz = 0.0
        if vel is not None and vel.get('valid', True):
            vx, vy, vz = frames.flu_velocity_to_navdata(*(float(v) for v in vel['linear']))
        range_mm = 0
        if sonar is not None and math.isfinite(float(sonar['range'])):
            range_mm = frames.altitude_m_to_mm(float(sonar['range']))
        demo = DemoOption(
            ctrl_state=self.control_state_word(),
            vbat_flying_percentage=int(max(0.0, min(100.0, battery['percent']))),
            theta=theta, phi=phi, psi=psi,
            # The drone's estimated altitude reads 0 on the ground (reference §3.7).
            altitude=range_mm if airborne else 0, vx=vx, vy=vy, vz=vz)
        out: dict[int, object] = {0: demo}
        t = now - (self.boot_time or 0.0)
        out[1] = TimeOption(frames.seconds_to_navdata_time(max(t, 0.0)))
        out[2] = RawMeasuresOption(vbat_raw=int(round(1000.0 * float(battery['voltage']))),
                                   alt_temp_raw=range_mm)
        if imu is not None:
            accs = frames.flu_specific_force_to_phys_accs(
                *(float(v) for v in imu['linear_acceleration']))
            gyros = frames.flu_rates_to_phys_gyros(*(float(v) for v in imu['angular_velocity']))
            out[3] = PhysMeasuresOption(phys_accs=tuple(accs), phys_gyros=tuple(gyros))
        out[10] = AltitudeOption(altitude_vision=range_mm, altitude_vz=-vz,
                                 altitude_raw=range_mm)
        # Peers read the word's bits as a float q and report 1 - q: q = 0 is a perfect link.
        out[26] = WifiOption(0)
        return out
