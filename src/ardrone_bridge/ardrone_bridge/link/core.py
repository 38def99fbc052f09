"""The AR.Drone 2.0 link protocol core: what to send when, and what to make of each navdata.

Pure: no sockets, no threads, no clock. Time comes in as ``now`` (steady-clock seconds) with every
event (a tick, a navdata datagram, a command); what goes out is a :class:`TickOutput` (AT
datagrams, the navdata trigger). :class:`~ardrone_bridge.link.io.ArdroneLink` drives it from its
sockets and threads; the unit tests drive it on a fake clock.

Protocol (``docs/reference/ardrone_protocol.md``, "reference §n"; docs/bridge.md):

* Session start (§3.1): a trigger datagram ``01 00 00 00`` to drone:5554 from the navdata socket
  (the drone streams navdata to the source address of the trigger); re-sent every
  ``retrigger_s`` while no navdata arrives. On the first navdata the configuration handshake runs:
  one ``AT*CONFIG`` at a time (``general:navdata_demo`` first), wait for state bit 6 (ACK), send
  ``AT*CTRL=<seq>,5,0`` every tick until bit 6 clears, next one. No navdata for
  ``session_timeout_s`` (2 s, the drone's link-loss time): a fresh session — sequence numbers
  restart at 1, the handshake runs again. The REF take-off bit keeps its last commanded value
  across sessions (no surprise land or take-off on a reconnect).
* Every ``tick_s`` (30 ms, §2.3): ``AT*REF`` (once the drone's flight state is known: a bridge
  started next to a flying drone must not send "land") and ``AT*PCMD``; ``AT*COMWDG`` first when
  navdata reports the com-watchdog bit 30 outside bootstrap. :func:`next_tick` is the absolute
  schedule of those ticks.
* Command watchdog (reliability case #1): no fresh command for ``hover_timeout_s`` (250 ms) → PCMD
  hover (flag 0) until a fresh command arrives; none for ``land_timeout_s`` (2 s) while flying →
  land (take-off bit cleared). The bridge never sets the emergency bit while the drone flies; a
  ``reset`` on the ground sends one tick with bit 8 (the drone toggles emergency on that edge).
* Navdata is accepted only from ``(drone_ip, navdata_port)``; everything else is dropped and
  counted (``link.foreign_navdata``); undecodable packets are counted by reason
  (``navdata.<reason>``), out-of-order ones (``link.navdata_out_of_order``) too; a lower sequence
  is accepted once after a com-watchdog packet (the drone resets its counter then, §2.3).
* Uncommanded state (reliability case #23, docs/bridge.md "Uncommanded state (SECURITY alarm)"):
  every accepted navdata is compared with what the bridge itself sent (REF take-off level, REF
  emergency pulses, CONFIG) and when; a transition the bridge did not command and the firmware
  would not make by itself raises a latched :class:`SecurityAlarm` that carries the offending
  bits. It changes nothing the bridge sends: acting on it is the safety supervisor's job.

Safety guard: a non-loopback ``drone_ip`` is refused unless ``allow_non_loopback`` is true, so no
test or CI run can send a packet to a real network.
"""
from __future__ import annotations

import collections
import dataclasses
import ipaddress
import math
from dataclasses import dataclass, field

from ..at_commands import (CTRL_MODE_ACK, REF_BASE, REF_EMERGENCY_BIT, REF_TAKEOFF_BIT, AtCommand,
                           AtEncoder, Comwdg, Config, Ctrl, Pcmd, Ref, config_value_text)
from ..errors import BridgeProtocolError, DecodeCounters
from ..navdata import ControlState, DroneState, DroneStateFlag, NavdataPacket, decode_navdata

__all__ = [
    'NAVDATA_TRIGGER',
    'LinkConfigError',
    'LinkConfig',
    'TickOutput',
    'SecurityAlarm',
    'SECURITY_REASONS',
    'flight_phase',
    'next_tick',
    'LinkCore',
    'check_drone_address',
    'resolve_bind_address',
]


#: The SDK's navdata trigger: int32 1 (unicast), reference §3.1.
NAVDATA_TRIGGER = b'\x01\x00\x00\x00'


class LinkConfigError(ValueError):
    """A link setting is invalid or unsafe (e.g. a non-loopback drone address without opt-in)."""


def check_drone_address(drone_ip: str, allow_non_loopback: bool) -> str:
    """Validate the drone's IPv4 address; refuse non-loopback ones unless allowed.

    Returns:
        the normalised address text.
    Raises:
        LinkConfigError: not an IPv4 address, or not loopback without ``allow_non_loopback``.
    """
    try:
        address = ipaddress.IPv4Address(str(drone_ip).strip())
    except ValueError:
        raise LinkConfigError(f'drone_ip {drone_ip!r} is not an IPv4 address') from None
    if address.is_unspecified or address.is_multicast or str(address).endswith('.255'):
        raise LinkConfigError(f'drone_ip {drone_ip} is not a unicast address')
    if not address.is_loopback and not allow_non_loopback:
        raise LinkConfigError(
            f'drone_ip {drone_ip} is not a loopback address: refusing to send to a real network; '
            'set allow_non_loopback to true to fly a real drone (docs/bridge.md)')
    return str(address)


def resolve_bind_address(bind_address: str, drone_ip: str) -> str:
    """Local address of the bridge's sockets: ``auto`` → 127.0.0.1 for a loopback drone, else
    0.0.0.0 (every interface; the drone answers to the trigger's source address)."""
    if bind_address in ('', 'auto'):
        return '127.0.0.1' if ipaddress.IPv4Address(drone_ip).is_loopback else '0.0.0.0'
    try:
        return str(ipaddress.IPv4Address(bind_address))
    except ValueError:
        raise LinkConfigError(f'bind_address {bind_address!r} is not an IPv4 address') from None


@dataclass(frozen=True)
class LinkConfig:
    """Settings of one drone link (times in seconds on the steady clock).

    Args:
        drone_ip: the drone's address (factory AR.Drone: 192.168.1.1; tests: 127.0.0.x).
        allow_non_loopback: permit a non-loopback ``drone_ip`` (real flights only).
        bind_address: local address of the sockets (``auto``: see :func:`resolve_bind_address`).
        at_port, navdata_port, video_port: the drone's ports (5556, 5554, 5555).
        tick_s: AT send period (30 ms, Developer Guide).
        hover_timeout_s: no fresh command for this long → PCMD hover (250 ms).
        land_timeout_s: no fresh command for this long while flying → land (2 s).
        retrigger_s: re-send the navdata trigger after this long without navdata.
        session_timeout_s: no navdata for this long → fresh session (2 s).
        config_ack_timeout_s: re-send a CONFIG whose ACK (bit 6) has not come by then.
        configs: ``(key, value)`` CONFIG commands of the handshake, in order
            (``general:navdata_demo`` is put first when absent).
        navdata_demo: the mode requested (True: demo ≈ 15 Hz, False: full ≈ 200 Hz); used for the
            link-quality estimate.
        video: connect the TCP video client.
        video_reconnect_s: delay between video connection attempts.
        tick_nice: nice value asked for the tick thread (< 0 = higher priority, needs privilege;
            0 = leave it).
        transition_window_s: how long after the bridge last sent a REF take-off level, land
            level or emergency pulse (or a CONFIG) a matching transition in navdata still counts
            as commanded (1.0 s; docs/bridge.md "Uncommanded state").
        link_loss_excuse_s: a landing the bridge did not command is the drone's own link-loss
            landing (no alarm) when no navdata showed the drone hearing the bridge (bit 30
            clear) for this long (1.0 s; the firmware lands after 2 s without AT traffic).
    """

    drone_ip: str
    allow_non_loopback: bool = False
    bind_address: str = 'auto'
    at_port: int = 5556
    navdata_port: int = 5554
    video_port: int = 5555
    tick_s: float = 0.03
    hover_timeout_s: float = 0.25
    land_timeout_s: float = 2.0
    retrigger_s: float = 0.3
    session_timeout_s: float = 2.0
    config_ack_timeout_s: float = 0.5
    configs: tuple[tuple[str, str], ...] = ()
    navdata_demo: bool = True
    video: bool = True
    video_reconnect_s: float = 1.0
    tick_nice: int = -10
    transition_window_s: float = 1.0
    link_loss_excuse_s: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'drone_ip',
                           check_drone_address(self.drone_ip, self.allow_non_loopback))
        object.__setattr__(self, 'bind_address',
                           resolve_bind_address(self.bind_address, self.drone_ip))
        for name in ('at_port', 'navdata_port', 'video_port'):
            port = getattr(self, name)
            if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
                raise LinkConfigError(f'{name}={port!r} is not a port number')
        for name in ('tick_s', 'hover_timeout_s', 'land_timeout_s', 'retrigger_s',
                     'session_timeout_s', 'config_ack_timeout_s', 'video_reconnect_s',
                     'transition_window_s', 'link_loss_excuse_s'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise LinkConfigError(f'{name}={value!r} must be a positive number of seconds')
        if isinstance(self.tick_nice, bool) or not isinstance(self.tick_nice, int) or not (
                -20 <= self.tick_nice <= 0):
            raise LinkConfigError(f'tick_nice={self.tick_nice!r} must be an integer in [-20, 0]')
        if not self.tick_s < self.hover_timeout_s < self.land_timeout_s:
            raise LinkConfigError('need tick_s < hover_timeout_s < land_timeout_s')
        demo = ('general:navdata_demo', config_value_text(bool(self.navdata_demo)))
        configs = tuple((str(k), str(v)) for k, v in self.configs)
        if not any(k == demo[0] for k, _ in configs):
            configs = (demo, *configs)
        for key, value in configs:
            Config(key, value).args()  # refuses injection (quote, CR, LF) before anything is sent
        object.__setattr__(self, 'configs', configs)

    @property
    def expected_navdata_hz(self) -> float:
        """Navdata rate of the requested mode [Hz] (reference §3.1)."""
        return 15.0 if self.navdata_demo else 200.0


@dataclass
class TickOutput:
    """What one tick sends: AT datagrams to drone:at_port, and whether to send the trigger."""

    datagrams: list[bytes] = field(default_factory=list)
    commands: list[AtCommand] = field(default_factory=list)
    send_trigger: bool = False


#: Codes of :attr:`SecurityAlarm.reason`, one per detector rule (docs/bridge.md).
SECURITY_REASONS = (
    'uncommanded_takeoff',          # left the ground while the bridge sent "land"
    'uncommanded_landing',          # started landing while the bridge sent "fly", no own reason
    'uncommanded_emergency',        # emergency without a bridge bit-8 pulse, not the firmware's
    'uncommanded_emergency_clear',  # emergency left without a bridge bit-8 pulse
    'foreign_config',               # config ACK (bit 6) rose without a CONFIG from the bridge
    'flight_animation',             # TRANS_LOOPING: the bridge never sends control:flight_anim
)

#: ctrl_state majors of a drone in the air and not landing (reference §3.6).
_UP_MAJORS = frozenset({ControlState.TRANS_TAKEOFF, ControlState.FLYING, ControlState.HOVERING,
                        ControlState.TRANS_GOTOFIX, ControlState.TRANS_LOOPING})
#: Bits set when the firmware raised the emergency itself: the emergency reasons FreeFlight
#: reads from navdata (cut-out, motors, PIC/ADC watchdog, angles, battery, ultrasound)...
_FIRMWARE_EMERGENCY_BITS = ('cutout', 'motors_problem', 'adc_watchdog', 'angles_out_of_range',
                            'vbat_low', 'ultrasound_deaf')
#: ... and bits whose absence is one (camera: video thread off; PIC version not OK).
_FIRMWARE_EMERGENCY_MISSING = ('video_thread_on', 'pic_version_ok')
#: Bits that explain a landing the bridge did not command: the firmware lands by itself on a
#: low battery, a lost link, an emergency and its causes, a software fault ("land ASAP").
_SELF_LANDING_BITS = ('vbat_low', 'com_lost', 'software_fault', 'emergency', 'cutout',
                      'motors_problem', 'angles_out_of_range')


_STATE_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(DroneState))


def _flag_name(field_name: str) -> str:
    """SDK-like name of a :class:`DroneState` field (``fly`` → ``FLY``, ``command_ack`` →
    ``COMMAND``, ``user_emergency_landing`` → ``USER_EL``)."""
    return DroneStateFlag(1 << _STATE_FIELD_NAMES.index(field_name)).name or field_name


def _major_name(major: int | None) -> str:
    if major is None:
        return 'unknown'
    try:
        return ControlState(major).name
    except ValueError:
        return str(major)


def flight_phase(state: DroneState, major: int | None, previous: str | None) -> tuple[str, bool]:
    """The drone's phase from one navdata packet: ``ground``, ``up`` (taking off, hovering,
    flying) or ``landing``; and whether it is known (from ``ctrl_state``) or inferred.

    Args:
        state: the state word (bit 0 FLY).
        major: ``demo.ctrl_state >> 16`` (:class:`~ardrone_bridge.navdata.ControlState`), None
            without a demo option (bootstrap).
        previous: the phase of the previous packet (None: none yet).
    Returns:
        ``(phase, known)``. FLY = 0 is ``ground`` (known); FLY = 1 without a ctrl_state that says
        more keeps a previous ``landing`` (a landing drone in bootstrap is still landing), else
        ``up``, and is marked not known: a landing cannot be told from a hover by that bit alone.
    """
    if major is not None:
        if major == ControlState.TRANS_LANDING:
            return 'landing', True
        if major in _UP_MAJORS:
            return 'up', True
    if not state.fly:
        return 'ground', True
    return ('landing' if previous == 'landing' else 'up'), False



def next_tick(due: float, now: float, tick_s: float) -> tuple[float, float]:
    """The absolute tick schedule: the tick after the one ``due`` and how long to wait for it.

    Args:
        due: when the tick just sent was due [s].
        now: the time after sending it [s].
        tick_s: the tick period [s].
    Returns:
        ``(next_due, delay)``: ``due + tick_s`` (no drift) and the wait until then (≤ 0: late,
        send at once); after a stall of more than a tick, ``now + tick_s`` and a full tick
        instead (resynchronise rather than send a burst of catch-up ticks).
    """
    due += tick_s
    delay = due - now
    if delay < -tick_s:
        return now + tick_s, tick_s
    return due, delay


@dataclass(frozen=True)
class SecurityAlarm:
    """An uncommanded transition seen in navdata (reliability case #23).

    Attributes:
        reason: one of :data:`SECURITY_REASONS`.
        bits: SDK names of the offending state bits (``FLY``, ``EMERGENCY``, ``USER_EL``,
            ``COMMAND``), empty when only ``ctrl_state`` shows it.
        state_word: the packet's 32-bit state word.
        ctrl_state: the packet's ``demo.ctrl_state`` (major << 16 | minor), None without demo.
        commanded: what the bridge had sent, e.g. ``land (REF bit 9 clear) since 12.340 s``.
        observed: what the drone did, e.g. ``ground -> up (ctrl_state TRANS_TAKEOFF/0, FLY=1)``.
        time: steady-clock receive time of the offending packet [s].
        sequence: its navdata sequence number.
    """

    reason: str
    bits: tuple[str, ...]
    state_word: int
    ctrl_state: int | None
    commanded: str
    observed: str
    time: float
    sequence: int

    @property
    def ctrl_state_text(self) -> str:
        """``MAJOR/minor`` (``TRANS_TAKEOFF/0``), or empty without demo."""
        if self.ctrl_state is None:
            return ''
        return f'{_major_name(self.ctrl_state >> 16)}/{self.ctrl_state & 0xFFFF}'

    @property
    def summary(self) -> str:
        """One line for logs and the diagnostics message."""
        bits = '|'.join(self.bits) or '-'
        return (f'{self.reason}: state 0x{self.state_word:08X} bits {bits}'
                f'{" ctrl_state " + self.ctrl_state_text if self.ctrl_state is not None else ""};'
                f' commanded {self.commanded}; observed {self.observed}; navdata seq '
                f'{self.sequence} at {self.time:.3f} s')


class _ConfigStep:
    """One CONFIG of the handshake and its phase: send → wait_ack → clear_ack → done."""

    __slots__ = ('command', 'phase', 'sent_at')

    def __init__(self, command: Config | None, phase: str = 'send') -> None:
        self.command = command
        self.phase = phase
        self.sent_at = 0.0


class LinkCore:
    """The link's state machine (no sockets, no threads; ``now`` is steady-clock seconds).

    Thread safety: callers serialise access
    (:class:`~ardrone_bridge.link.io.ArdroneLink` holds a lock).
    """

    def __init__(self, config: LinkConfig, counters: DecodeCounters | None = None) -> None:
        self.config = config
        self.counters = counters if counters is not None else DecodeCounters()
        self.encoder = AtEncoder()
        self.pcmd = Pcmd.hover()
        self.last_command_at: float | None = None
        self.commanded_fly: bool | None = None  # None until the drone's state is known
        self.fly_since: float | None = None
        self.emergency_pulse = False
        self.hover_timed_out = False
        self.drone_state: DroneState | None = None
        self.last_packet: NavdataPacket | None = None
        self.last_navdata_at: float | None = None
        self.last_trigger_at: float | None = None
        self.session_started_at: float | None = None
        self.session = 0
        self._navdata_seq: int | None = None
        self._seq_reset_allowed = False
        self._comwdg_pending = False
        self._configs: collections.deque[_ConfigStep] = collections.deque()
        self._rx_times: collections.deque[float] = collections.deque()
        self.events: collections.Counter[str] = collections.Counter()
        self.last_event: dict[str, float] = {}
        # Uncommanded-state detector (case #23): what the bridge sent and when [steady s] ...
        self._ref_takeoff_at: float | None = None  # last REF with bit 9 set
        self._ref_land_at: float | None = None  # last REF with bit 9 clear
        self._ref_emergency_at: float | None = None  # last REF with bit 8 (emergency toggle)
        self._config_sent_at: float | None = None  # last CONFIG of the handshake
        # ... and what the drone showed
        self._phase: tuple[str, bool] | None = None  # flight_phase() of the last packet
        self._major: int | None = None  # its ctrl_state major
        self._drone_heard_at: float | None = None  # last packet with bit 30 clear (heard us)
        self._prev_rx_at: float | None = None  # receive time of the last accepted packet
        self._session_ack: bool | None = None  # bit 6 of the last packet of this session
        #: the latched alarm (None: none since the last operator reset)
        self.security_alarm: SecurityAlarm | None = None
        #: the latest detection (latched or not) and the number of detections
        self.last_security: SecurityAlarm | None = None
        self.security_alarms = 0
        self._new_session(None)

    # ------------------------------------------------------------------ inputs from the graph
    def set_command(self, pcmd: Pcmd | None, now: float) -> None:
        """A fresh motion command (``None``: the caller's command was invalid → hover, and it
        does not count as fresh: a stream of invalid commands ends in the watchdogs)."""
        if pcmd is None:
            self.pcmd = Pcmd.hover()
            self.counters.increment('link.invalid_command')
            return
        self.pcmd = pcmd
        self.last_command_at = now
        if self.hover_timed_out:
            self.hover_timed_out = False
            self._event('command_resumed', now)

    def takeoff(self, now: float) -> None:
        """Ask to fly (REF bit 9 set from the next tick); starts the land watchdog's clock."""
        if self.drone_state is not None and self.drone_state.emergency:
            self._event('takeoff_refused_emergency', now)
            return
        if not self.commanded_fly:
            self.fly_since = now
        self.commanded_fly = True
        self._event('takeoff', now)

    def land(self, now: float) -> None:
        """Ask to land (REF bit 9 cleared)."""
        self.commanded_fly = False
        self._event('land', now)

    def reset(self, now: float) -> bool:
        """Emergency toggle, only on the ground: one tick with REF bit 8. Returns False (and
        counts ``reset_refused_in_flight``) while flying or commanded to fly."""
        flying = bool(self.commanded_fly) or (self.drone_state is not None and
                                              self.drone_state.fly)
        if flying:
            self._event('reset_refused_in_flight', now)
            return False
        self.emergency_pulse = True
        self._event('reset', now)
        return True

    def clear_security_alarm(self, now: float) -> bool:
        """Operator reset of the latched SECURITY alarm, only on the ground. Returns False (and
        counts ``security_reset_refused_in_flight``) while flying or commanded to fly; True
        otherwise (also when no alarm was latched). The detection count is kept."""
        flying = bool(self.commanded_fly) or (self.drone_state is not None and
                                              self.drone_state.fly)
        if flying:
            self._event('security_reset_refused_in_flight', now)
            return False
        if self.security_alarm is not None:
            self.security_alarm = None
            self._event('security_reset', now)
        return True

    # ------------------------------------------------------------------ the tick
    def tick(self, now: float) -> TickOutput:
        """Everything to send at time ``now`` (call every ``tick_s``)."""
        c = self.config
        out = TickOutput()
        # Session supervision: navdata silent for 2 s → the drone has dropped us; start again.
        if self.last_navdata_at is not None and now - self.last_navdata_at > c.session_timeout_s:
            self._new_session(now)
            self._event('session_lost', now)
        last_heard = self.last_navdata_at if self.last_navdata_at is not None else -math.inf
        last_trigger = self.last_trigger_at if self.last_trigger_at is not None else -math.inf
        if now - max(last_heard, last_trigger) >= c.retrigger_s:
            out.send_trigger = True
            self.last_trigger_at = now
            self.counters.increment('link.triggers_sent')

        commands: list[AtCommand] = []
        if self._comwdg_pending:
            commands.append(Comwdg())
            self._comwdg_pending = False
            self._event('comwdg_sent', now)
        self._command_watchdogs(now)
        if self.commanded_fly is not None:
            value = REF_BASE | (REF_TAKEOFF_BIT if self.commanded_fly else 0)
            # Bit 8 only on the ground (reset() refuses in flight; checked again here).
            if self.emergency_pulse and not self.commanded_fly and not (
                    self.drone_state is not None and self.drone_state.fly):
                value |= REF_EMERGENCY_BIT
            self.emergency_pulse = False
            commands.append(Ref(value))
            if value & REF_TAKEOFF_BIT:
                self._ref_takeoff_at = now
            else:
                self._ref_land_at = now
            if value & REF_EMERGENCY_BIT:
                self._ref_emergency_at = now
        commands.append(self.pcmd if not self.hover_timed_out else Pcmd.hover())
        handshake = self._handshake_command(now)
        if handshake is not None:
            commands.append(handshake)
            if isinstance(handshake, Config):
                self._config_sent_at = now
        out.commands = commands
        out.datagrams = self.encoder.encode_batch(commands)
        self.counters.increment('link.at_datagrams', len(out.datagrams))
        self.counters.increment('link.at_commands', len(commands))
        return out

    def _command_watchdogs(self, now: float) -> None:
        c = self.config
        age = math.inf if self.last_command_at is None else now - self.last_command_at
        if age >= c.hover_timeout_s and not self.hover_timed_out:
            self.hover_timed_out = True
            self._event('hover_timeout', now)
        if self.commanded_fly:
            since = max(self.last_command_at if self.last_command_at is not None else -math.inf,
                        self.fly_since if self.fly_since is not None else -math.inf)
            if now - since >= c.land_timeout_s:
                self.commanded_fly = False
                self._event('land_timeout', now)

    def _handshake_command(self, now: float) -> AtCommand | None:
        if self.session_started_at is None or not self._configs:
            return None  # no navdata yet in this session: no ACK feedback to wait for
        step = self._configs[0]
        if step.phase == 'wait_ack' and now - step.sent_at > self.config.config_ack_timeout_s:
            step.phase = 'send'
            self.counters.increment('link.config_retries')
        if step.phase == 'send' and step.command is not None:
            step.phase = 'wait_ack'
            step.sent_at = now
            return step.command
        if step.phase == 'clear_ack':
            return Ctrl(CTRL_MODE_ACK, 0)
        return None

    # ------------------------------------------------------------------ navdata
    def on_navdata(self, data: bytes, source: tuple[str, int], now: float) -> NavdataPacket | None:
        """A datagram received on the navdata socket from ``source`` = (ip, port).

        Returns the packet when accepted (right source, decodes, in order), else None (counted).
        """
        c = self.config
        if tuple(source[:2]) != (c.drone_ip, c.navdata_port):
            self.counters.increment('link.foreign_navdata')
            return None
        try:
            packet = decode_navdata(data)
        except BridgeProtocolError as error:
            self.counters.record(error)
            return None
        if self._navdata_seq is not None and packet.sequence <= self._navdata_seq:
            if not self._seq_reset_allowed:
                self.counters.increment('link.navdata_out_of_order')
                return None
            self._seq_reset_allowed = False
            self._event('navdata_sequence_reset', now)
        self._navdata_seq = packet.sequence
        self.counters.increment('link.navdata_ok')
        state = packet.state
        if self.session_started_at is None:
            self.session_started_at = now
            self._event('session_started', now)
            if self.commanded_fly is None:
                # Adopt the drone's state: never land (or take off) a drone because we connected.
                self.commanded_fly = state.fly
                if state.fly:
                    self.fly_since = now
        self.last_navdata_at = now
        self._rx_times.append(now)
        while self._rx_times and now - self._rx_times[0] > 1.0:
            self._rx_times.popleft()
        if state.com_watchdog and not state.navdata_bootstrap:
            if not self._comwdg_pending:
                self.counters.increment('link.com_watchdog_seen')
            self._comwdg_pending = True
            self._seq_reset_allowed = True
        if state.emergency and (self.drone_state is None or not self.drone_state.emergency):
            self._event('drone_emergency', now)
        # Before the handshake advances: a CONFIG of ours still waiting for its ACK explains one.
        self._check_uncommanded(packet, now)
        self._session_ack = state.command_ack
        if not (state.com_watchdog or state.navdata_bootstrap or state.com_lost):
            self._drone_heard_at = now
        self._advance_handshake(state)
        self.drone_state = state
        self.last_packet = packet
        return packet

    def _advance_handshake(self, state: DroneState) -> None:
        if not self._configs:
            if state.command_ack:  # a stale ACK (e.g. of an earlier session): clear it
                self._configs.append(_ConfigStep(None, 'clear_ack'))
            return
        step = self._configs[0]
        if step.phase == 'send' and state.command_ack:
            # A stale ACK before our CONFIG went out would be mistaken for its ACK: clear it first.
            self._configs.appendleft(_ConfigStep(None, 'clear_ack'))
            return
        if step.phase == 'wait_ack' and state.command_ack:
            step.phase = 'clear_ack'
        elif step.phase == 'clear_ack' and not state.command_ack:
            self._configs.popleft()
            if step.command is not None:
                self.counters.increment('link.configs_acked')
            if self._configs and state.command_ack:
                self._configs[0].phase = 'clear_ack'

    # ------------------------------------------------------------------ uncommanded state (#23)
    def _recent(self, sent_at: float | None, now: float) -> bool:
        """Was ``sent_at`` early enough before the transition to explain it? The transition
        happened somewhere after the previous accepted packet (a navdata gap hides when), so the
        window reaches back from that packet's receive time, not from ``now``."""
        since = now if self._prev_rx_at is None else self._prev_rx_at
        return sent_at is not None and sent_at >= since - self.config.transition_window_s

    def _ago(self, sent_at: float | None, now: float, what: str) -> str:
        return f'never a {what}' if sent_at is None else f'last {what} {now - sent_at:.3f} s ago'

    def _check_uncommanded(self, packet: NavdataPacket, now: float) -> None:
        """Compare one accepted packet with what the bridge sent (docs/bridge.md, "Uncommanded
        state"). Only transitions count, never levels: a drone still landing seconds after
        "land" is no news; the first packet the bridge ever sees has nothing to compare with."""
        c = self.config
        state = packet.state
        demo = packet.demo
        major = demo.control_state if demo is not None else None
        previous = self.drone_state
        prev_phase = self._phase
        prev_major = self._major
        phase = flight_phase(state, major, prev_phase[0] if prev_phase else None)
        self._phase = phase
        self._major = major
        findings: list[tuple[str, tuple[str, ...], str, str]] = []
        ctrl = '' if demo is None else f'ctrl_state {_major_name(major)}/{demo.control_minor}, '
        if previous is not None and prev_phase is not None:
            moved = f'{prev_phase[0]} -> {phase[0]} ({ctrl}FLY={int(state.fly)})'
            # 1. Left the ground (or stopped landing) while the bridge sent "land".
            took_off = (prev_phase[0] == 'ground' and phase[0] in ('up', 'landing')) or (
                prev_phase[0] == 'landing' and phase[0] == 'up')
            if took_off and not self._recent(self._ref_takeoff_at, now):
                findings.append(('uncommanded_takeoff', ('FLY',) if state.fly else (),
                                 'land (REF bit 9 clear; ' +
                                 self._ago(self._ref_takeoff_at, now, 'take-off REF') + ')',
                                 moved))
            # 2. Started landing while the bridge sent "fly", with no reason of its own. A
            #    phase inferred from FLY alone may have been a landing already: no verdict.
            landed = prev_phase == ('up', True) and phase[0] in ('landing', 'ground')
            if landed and not self._recent(self._ref_land_at, now):
                reasons = [b for b in _SELF_LANDING_BITS
                           if getattr(state, b) or getattr(previous, b)]
                deaf = (self._drone_heard_at is None
                        or now - self._drone_heard_at >= c.link_loss_excuse_s)
                if reasons or deaf:
                    self._event('drone_own_landing', now)
                else:
                    findings.append(('uncommanded_landing', ('FLY',),
                                     'fly (REF bit 9 set; ' +
                                     self._ago(self._ref_land_at, now, 'land REF') + ')',
                                     moved + '; no VBAT_LOW, COM_LOST, emergency or fault bit, '
                                     'drone heard the bridge '
                                     f'{now - self._drone_heard_at:.3f} s ago'))
            # 3. Emergency toggled without a bridge bit-8 pulse (the bridge never sends one in
            #    flight). The firmware's own emergencies carry a reason bit; USER_EL says a REF.
            if state.emergency != previous.emergency and not self._recent(
                    self._ref_emergency_at, now):
                pulse = self._ago(self._ref_emergency_at, now, 'emergency pulse')
                if not state.emergency:
                    findings.append(('uncommanded_emergency_clear', ('EMERGENCY',),
                                     f'no emergency toggle ({pulse})', 'emergency cleared'))
                else:
                    causes = [_flag_name(b) for b in _FIRMWARE_EMERGENCY_BITS
                              if getattr(state, b)]
                    causes += [f'!{_flag_name(b)}' for b in _FIRMWARE_EMERGENCY_MISSING
                               if not getattr(state, b)]
                    if state.user_emergency_landing or not causes:
                        findings.append((
                            'uncommanded_emergency',
                            ('EMERGENCY', 'USER_EL') if state.user_emergency_landing else
                            ('EMERGENCY',), f'no emergency toggle ({pulse})',
                            'emergency set' + (' by a user REF (USER_EL)'
                                               if state.user_emergency_landing
                                               else ' with no firmware reason bit') +
                            f' while {prev_phase[0]}'))
                    else:
                        self._event('drone_own_emergency', now)
        # 4. The config ACK rose with no CONFIG of ours outstanding: someone else sent one.
        if self._session_ack is False and state.command_ack and not any(
                step.phase == 'wait_ack' for step in self._configs) and not self._recent(
                    self._config_sent_at, now):
            findings.append(('foreign_config', ('COMMAND',),
                             'no CONFIG outstanding (' +
                             self._ago(self._config_sent_at, now, 'CONFIG') + ')',
                             'config ACK bit 6 set'))
        # 5. A flip: only a control:flight_anim CONFIG starts one, and the bridge sends none.
        if (major == ControlState.TRANS_LOOPING and prev_major != ControlState.TRANS_LOOPING
                and not any(k == 'control:flight_anim' for k, _ in c.configs)):
            findings.append(('flight_animation', (), 'no control:flight_anim',
                             f'ctrl_state {_major_name(major)}'))
        self._prev_rx_at = now
        for reason, bits, commanded, observed in findings:
            self._raise(SecurityAlarm(reason, bits, state.to_word(),
                                      None if demo is None else int(demo.ctrl_state),
                                      commanded, observed, now, packet.sequence))

    def _raise(self, alarm: SecurityAlarm) -> None:
        self.security_alarms += 1
        self.last_security = alarm
        self.counters.increment(f'security.{alarm.reason}')
        self._event('security_alarm', alarm.time)
        if self.security_alarm is None:
            self.security_alarm = alarm  # latched: the first one is kept until the reset

    # ------------------------------------------------------------------ state
    def _new_session(self, now: float | None) -> None:
        self.encoder.reset()
        self.session += 1
        self.session_started_at = None
        self.last_navdata_at = None
        self.last_trigger_at = None  # a new session starts with a trigger at once
        self._navdata_seq = None
        self._seq_reset_allowed = False
        self._comwdg_pending = False
        self._session_ack = None  # an ACK in the first packet of a session is no edge
        self._rx_times.clear()
        self._configs = collections.deque(_ConfigStep(Config(k, v)) for k, v in self.config.configs)

    def _event(self, name: str, now: float) -> None:
        self.events[name] += 1
        self.last_event[name] = now

    @property
    def configured(self) -> bool:
        """True once every CONFIG of this session has been acknowledged."""
        return self.session_started_at is not None and not self._configs

    def link_quality(self, now: float) -> float:
        """Navdata packets received in the last second over the expected rate, in [0, 1]."""
        recent = [t for t in self._rx_times if now - t <= 1.0]
        return min(1.0, len(recent) / self.config.expected_navdata_hz)

    def security_status(self) -> dict[str, object]:
        """The latched SECURITY alarm as diagnostics values (empty strings / None: no alarm)."""
        a = self.security_alarm
        return {
            'security_alarm': a is not None,
            'security_reason': '' if a is None else a.reason,
            'security_bits': '' if a is None else '|'.join(a.bits),
            'security_state_word': '' if a is None else f'0x{a.state_word:08X}',
            'security_ctrl_state': '' if a is None else a.ctrl_state_text,
            'security_commanded': '' if a is None else a.commanded,
            'security_observed': '' if a is None else a.observed,
            'security_time_s': None if a is None else round(a.time, 3),
            'security_sequence': None if a is None else a.sequence,
            'security_alarms': self.security_alarms,
        }

    def state_bits(self) -> dict[str, object]:
        """Fault bits of the last accepted navdata (None before the first one): what the safety
        supervisor reads for reliability case #20."""
        s = self.drone_state
        bits = {'state.emergency': 'emergency', 'state.cutout': 'cutout',
                'state.angles_out_of_range': 'angles_out_of_range',
                'state.motors_fault': 'motors_problem', 'state.vbat_low': 'vbat_low',
                'state.software_fault': 'software_fault', 'state.com_lost': 'com_lost',
                'state.user_el': 'user_emergency_landing'}
        out: dict[str, object] = {k: None if s is None else bool(getattr(s, f))
                                  for k, f in bits.items()}
        out['state.word'] = None if s is None else f'0x{s.to_word():08X}'
        return out

    def status(self, now: float) -> dict[str, object]:
        """Snapshot for diagnostics: session, timers, security alarm, state bits, counters and
        events."""
        age = None if self.last_navdata_at is None else now - self.last_navdata_at
        cmd_age = None if self.last_command_at is None else now - self.last_command_at
        out: dict[str, object] = {
            'session': self.session,
            'connected': self.session_started_at is not None,
            'configured': self.configured,
            'link_quality': round(self.link_quality(now), 3),
            'navdata_age_s': None if age is None else round(age, 3),
            'command_age_s': None if cmd_age is None else round(cmd_age, 3),
            'commanded_fly': self.commanded_fly,
            'hover_timed_out': self.hover_timed_out,
            'next_seq': self.encoder.next_seq,
        }
        out.update(self.security_status())
        out.update(self.state_bits())
        out.update(self.counters.snapshot())
        out.update({f'event.{k}': v for k, v in sorted(self.events.items())})
        return out
