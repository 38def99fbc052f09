"""``ardrone_bridge``: one AR.Drone 2.0 on the wire ↔ the vehicle interface in its namespace.

Subscribes ``cmd_vel`` (TwistStamped fractions, docs/architecture.md), ``takeoff``, ``land``,
``reset`` (std_msgs/Empty); publishes ``imu``, ``velocity``, ``sonar_height``, ``battery``,
``flight_state`` (latched), ``front_camera/image_raw`` and ``front_camera/camera_info``, and
``/diagnostics``. A SECURITY alarm of the link (an uncommanded drone state, reliability case #23)
publishes the diagnostics at once, level ERROR, message ``SECURITY: ...``, and logs an ERROR line
with the bits; ``security_reset`` (std_msgs/Empty, on the ground only) clears the latched alarm.
A change of the link state (value ``link_state``: ``ok``, ``degraded`` — navdata below half its
rate, WARN —, ``interrupted`` — no navdata for ``navdata_gap_s``, ERROR —, ``lost`` — no
session, ERROR; reliability case #19, docs/bridge.md "Link loss") publishes them at once too,
from a watcher thread that sleeps until the silence would become an interruption.
The link itself is :class:`ardrone_bridge.link.io.ArdroneLink` (sockets, threads, the 30 ms
tick) driving :class:`ardrone_bridge.link.core.LinkCore` (handshake, command watchdogs, navdata
supervision), on the steady clock, independent of ROS time.

Exclusivity: two bridges on one machine must not drive the same drone address or use the same
ultrasound frequency. Each bridge holds an exclusive ``flock`` on ``<run_dir>/address-<ip>.lock``
and ``<run_dir>/ultrasound-<f>.lock`` for its lifetime; a second bridge fails at start-up (exit
status 2, naming the holder). The kernel drops the locks when a process dies, so a crash leaves no
stale lock. See docs/bridge.md.
"""
from __future__ import annotations

import fcntl
import math
import os
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, CameraInfo, Image, Imu, Range
from std_msgs.msg import Empty, String

from collab_uav_common.config import load_yaml
from collab_uav_common.errors import ConfigError
from collab_uav_common.params import param
from collab_uav_common.ros import conversions, qos
from collab_uav_common.ros.entry import run_node
from collab_uav_common.ros.parameters import declare_config

from . import bridge_messages as bm
from .at_commands import config_value_text
from .errors import VehicleLimitsError
from .frames import VehicleLimits, cmd_vel_to_pcmd
from .link.core import LinkConfig, LinkConfigError, SecurityAlarm
from .link.io import ArdroneLink
from .navdata import NavdataPacket

#: demo + time + raw_measures + phys_measures + altitude + vision_detect + wifi: the demo packet
#: with what the vehicle interface needs (rates, specific force, ultrasound, battery voltage).
DEFAULT_NAVDATA_OPTIONS = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 10) | (1 << 16) | (
    1 << 26)
#: pic:ultrasound_freq value → frequency [Hz] (reference §6)
ULTRASOUND_HZ = {7: 22.22, 8: 25.0}
#: the link-state watcher's longest sleep while navdata flows (a ``degraded`` ↔ ``ok`` change
#: shows within it) and its poll period while navdata is missing (recovery shows within it) [s]
LINK_WATCH_MAX_SLEEP_S = 0.1
LINK_WATCH_POLL_S = 0.02
#: ``link_state`` values, from the best to the worst (docs/bridge.md "Link loss")
LINK_STATES = ('ok', 'degraded', 'interrupted', 'lost')


def link_state(connected: bool, link_quality: float, navdata_age_s: float | None,
               navdata_gap_s: float) -> str:
    """The link as the diagnostics report it (reliability case #19).

    Args:
        connected: a navdata session is up (no 2 s silence since its first packet).
        link_quality: navdata packets of the last second over the mode's rate, [0, 1].
        navdata_age_s: time since the last accepted navdata [s] (None: none in this session).
        navdata_gap_s: a silence this long is an interruption [s].
    Returns:
        ``lost`` (no session: ERROR), ``interrupted`` (session kept, no navdata for
        ``navdata_gap_s``: ERROR), ``degraded`` (navdata below half its rate: WARN) or ``ok``.
    """
    if not connected:
        return 'lost'
    if navdata_age_s is None or navdata_age_s >= navdata_gap_s:
        return 'interrupted'
    if not link_quality >= 0.5:  # NaN counts as degraded
        return 'degraded'
    return 'ok'


def default_run_dir() -> str:
    """Where the bridges' lock files live: one folder per user on this machine."""
    return str(Path(tempfile.gettempdir()) / f'collab_uav_bridge-{os.getuid()}')


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    """Parameters of one bridge (one drone)."""

    drone_ip: str = param(description='the drone\'s IPv4 address (factory AR.Drone: 192.168.1.1; '
                          'emulator: 127.0.0.2, 127.0.0.3 ...); required, no default',
                          read_only=True)
    allow_non_loopback: bool = param(False, 'allow a drone_ip outside 127.0.0.0/8: set it only to '
                                     'fly real drones', read_only=True)
    bind_address: str = param('auto', 'local address of the sockets (auto: 127.0.0.1 for a '
                              'loopback drone, else every interface)', read_only=True)
    ultrasound_freq: int = param(8, 'pic:ultrasound_freq: 7 (22.22 Hz) or 8 (25 Hz); the two '
                                 'drones must differ', low=7, high=8, read_only=True)
    euler_angle_max: float = param(0.20943952, 'control:euler_angle_max: tilt of a full '
                                   'cmd_vel', unit='rad', low=0.01, high=0.52, read_only=True)
    control_vz_max: float = param(0.7, 'control:control_vz_max: climb rate of a full cmd_vel',
                                  unit='m/s', low=0.2, high=2.0, read_only=True)
    control_yaw: float = param(1.7453293, 'control:control_yaw: yaw rate of a full cmd_vel',
                               unit='rad/s', low=0.7, high=6.11, read_only=True)
    hover_timeout_s: float = param(0.25, 'no fresh cmd_vel for this long: hover (PCMD flag 0)',
                                   unit='s', low=0.05, high=1.0, read_only=True)
    land_timeout_s: float = param(2.0, 'no fresh cmd_vel for this long while flying: land',
                                  unit='s', low=0.5, high=10.0, read_only=True)
    session_timeout_s: float = param(2.0, 'no navdata for this long: start a fresh session',
                                     unit='s', low=0.5, high=10.0, read_only=True)
    retrigger_s: float = param(0.3, 're-send the navdata trigger after this long without navdata',
                               unit='s', low=0.05, high=5.0, read_only=True)
    tick_s: float = param(0.03, 'AT command period (REF + PCMD)', unit='s', low=0.01, high=0.05,
                          read_only=True)
    tick_nice: int = param(-10, 'nice value asked for the AT tick thread (negative = priority; '
                           'needs root, CAP_SYS_NICE or ulimit -e; refused silently, reported in '
                           'diagnostics)', low=-20, high=0, read_only=True)
    navdata_demo: bool = param(True, 'demo navdata (15 Hz) instead of full (200 Hz)',
                               read_only=True)
    navdata_options: int = param(DEFAULT_NAVDATA_OPTIONS, 'general:navdata_options bit mask '
                                 '(demo mode)', low=1, high=(1 << 28) - 1, read_only=True)
    video: bool = param(True, 'receive and publish the front camera (TCP 5555)', read_only=True)
    camera_file: str = param('camera_front', 'camera calibration YAML (config name or path) for '
                             'camera_info', read_only=True)
    yaw_offset_rad: float = param(0.0, 'yaw of the drone\'s psi = 0 direction (0: yaw = -psi, '
                                  'as ardrone_autonomy)', unit='rad', low=-math.pi,
                                  high=math.pi, read_only=True)
    at_port: int = param(5556, 'drone AT command port (UDP)', low=1, high=65535, read_only=True)
    navdata_port: int = param(5554, 'drone navdata port (UDP)', low=1, high=65535,
                              read_only=True)
    video_port: int = param(5555, 'drone video port (TCP)', low=1, high=65535, read_only=True)
    run_dir: str = param('', 'folder of the lock files that keep two bridges off one address or '
                         'ultrasound frequency (empty: a per-user folder in the temp dir)',
                         read_only=True)
    diagnostics_period_s: float = param(1.0, 'diagnostics period (a change of link_state or a '
                                        'SECURITY alarm publishes at once)', unit='s', low=0.05,
                                        high=60.0)
    navdata_gap_s: float = param(0.25, 'no navdata for this long (session kept): link_state '
                                 'interrupted, diagnostics ERROR (reliability case #19: flagged '
                                 'before 300 ms; above the 200 ms of a 5 Hz WiFi scan)',
                                 unit='s', low=0.05, high=2.0, read_only=True)
    security_window_s: float = param(1.0, 'a take-off, landing or emergency toggle in navdata '
                                     'counts as commanded up to this long after the bridge last '
                                     'sent the matching REF (docs/bridge.md, Uncommanded state)',
                                     unit='s', low=0.2, high=5.0, read_only=True)

    def __post_init__(self) -> None:
        try:
            self.limits()
        except VehicleLimitsError as err:
            raise ConfigError(str(err), key='euler_angle_max') from None
        if not self.tick_s < self.hover_timeout_s < self.land_timeout_s:
            raise ConfigError('need tick_s < hover_timeout_s < land_timeout_s',
                              key='hover_timeout_s')
        if not self.navdata_gap_s < self.session_timeout_s:
            raise ConfigError('need navdata_gap_s < session_timeout_s', key='navdata_gap_s')

    def limits(self) -> VehicleLimits:
        return VehicleLimits(self.euler_angle_max, self.control_vz_max, self.control_yaw)

    def link_config(self) -> LinkConfig:
        """The link settings, with the handshake's CONFIG commands."""
        configs = [('general:navdata_demo', config_value_text(self.navdata_demo))]
        if self.navdata_demo:
            configs.append(('general:navdata_options', str(self.navdata_options)))
        configs.append(('pic:ultrasound_freq', str(self.ultrasound_freq)))
        configs += list(self.limits().to_drone_config().items())
        try:
            return LinkConfig(
                drone_ip=self.drone_ip, allow_non_loopback=self.allow_non_loopback,
                bind_address=self.bind_address, at_port=self.at_port,
                navdata_port=self.navdata_port, video_port=self.video_port, tick_s=self.tick_s,
                hover_timeout_s=self.hover_timeout_s, land_timeout_s=self.land_timeout_s,
                retrigger_s=self.retrigger_s, session_timeout_s=self.session_timeout_s,
                configs=tuple(configs), navdata_demo=self.navdata_demo, video=self.video,
                tick_nice=self.tick_nice, transition_window_s=self.security_window_s)
        except LinkConfigError as err:
            raise ConfigError(str(err), key='drone_ip') from None


class BridgeLocks:
    """Exclusive locks on the drone address and the ultrasound frequency (held while open)."""

    def __init__(self, run_dir: str, drone_ip: str, ultrasound_freq: int, owner: str) -> None:
        folder = Path(run_dir or default_run_dir())
        folder.mkdir(parents=True, exist_ok=True)
        self.files = []
        try:
            for key, label in ((f'address-{drone_ip}', f'drone address {drone_ip}'),
                               (f'ultrasound-{ultrasound_freq}',
                                f'ultrasound frequency {ultrasound_freq}')):
                path = folder / f'{key}.lock'
                handle = open(path, 'a+', encoding='utf-8')  # noqa: SIM115
                try:
                    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    handle.seek(0)
                    holder = handle.read().strip() or 'another bridge'
                    handle.close()
                    raise ConfigError(f'{label} is already used by {holder} (lock {path}); two '
                                      'bridges may not share a drone address or an ultrasound '
                                      'frequency',
                                      key='drone_ip' if key.startswith('address') else
                                      'ultrasound_freq') from None
                handle.seek(0)
                handle.truncate()
                handle.write(f'{owner} (pid {os.getpid()})\n')
                handle.flush()
                self.files.append(handle)
        except BaseException:
            self.release()
            raise

    def release(self) -> None:
        for handle in self.files:
            try:
                fcntl.flock(handle, fcntl.LOCK_UN)
                handle.close()
            except OSError:
                pass
        self.files = []


class BridgeNode(Node):
    """Thin adapter: vehicle interface ↔ :class:`ArdroneLink`."""

    def __init__(self, **kwargs):
        super().__init__('ardrone_bridge', **kwargs)
        self.config = declare_config(self, BridgeConfig)
        c = self.config
        link_config = c.link_config()
        ns = self.get_namespace().strip('/')
        self.prefix = f'{ns}/' if ns else ''
        self.locks = BridgeLocks(c.run_dir, link_config.drone_ip, c.ultrasound_freq,
                                 f'{self.get_fully_qualified_name()}')
        self._last_flight_state: str | None = None
        self._published_link_state: str | None = None
        self._closing = False
        self._diag_lock = threading.Lock()  # the timer and the receive thread both publish
        self.invalid_commands = 0
        self.imu_pub = self.create_publisher(Imu, 'imu', qos.SENSOR_OUT)
        self.velocity_pub = self.create_publisher(TwistStamped, 'velocity', qos.SENSOR_OUT)
        self.sonar_pub = self.create_publisher(Range, 'sonar_height', qos.SENSOR_OUT)
        self.battery_pub = self.create_publisher(BatteryState, 'battery', qos.SENSOR_OUT)
        self.state_pub = self.create_publisher(String, 'flight_state', qos.LATCHED)
        self.diag_pub = self.create_publisher(conversions.DiagnosticArray, '/diagnostics',
                                              qos.STATE)
        self.camera = None
        if c.video:
            self.image_pub = self.create_publisher(Image, 'front_camera/image_raw',
                                                   qos.IMAGE_OUT)
            self.info_pub = self.create_publisher(CameraInfo, 'front_camera/camera_info',
                                                  qos.SENSOR_OUT)
            self.camera = self._load_camera(c.camera_file)
        self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_vel, qos.COMMAND)
        self.create_subscription(Empty, 'takeoff', lambda _m: self._action('takeoff'),
                                 qos.COMMAND)
        self.create_subscription(Empty, 'land', lambda _m: self._action('land'), qos.COMMAND)
        self.create_subscription(Empty, 'reset', lambda _m: self._action('reset'), qos.COMMAND)
        self.create_subscription(Empty, 'security_reset', lambda _m: self._security_reset(),
                                 qos.COMMAND)
        try:
            self.link = ArdroneLink(link_config, on_navdata=self._on_navdata,
                                    on_video_frame=self._on_video_frame,
                                    on_security_alarm=self._on_security_alarm)
        except OSError as err:
            self.locks.release()
            raise ConfigError(f'cannot open the link sockets on {link_config.bind_address}: '
                              f'{err}', key='bind_address') from None
        self.link.start()
        from rclpy.clock import Clock, ClockType
        self.create_timer(c.diagnostics_period_s, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        # A link-state change goes out at once (case #19: an interruption shows before 300 ms,
        # whatever diagnostics_period_s is). A thread of its own that sleeps until the moment
        # the silence becomes an interruption: no 50 Hz timer in the executor, whose callbacks
        # hold the interpreter lock the 30 ms keep-alive needs.
        self._watch_stop = threading.Event()
        self._watch_thread = threading.Thread(target=self._watch_link, name='link-state-watch',
                                              daemon=True)
        self._watch_thread.start()
        local = self.link.local_addresses()
        self.get_logger().info(
            f'bridge to {link_config.drone_ip}: AT from {local["at"]}, navdata on '
            f'{local["navdata"]}, ultrasound {c.ultrasound_freq} '
            f'({ULTRASOUND_HZ[c.ultrasound_freq]} Hz), navdata {"demo" if c.navdata_demo else "full"}')

    def _load_camera(self, name: str) -> dict[str, object]:
        cam = load_yaml(name)['camera']
        k = np.array([[cam['fx'], 0.0, cam['cx']], [0.0, cam['fy'], cam['cy']], [0, 0, 1.0]])
        return {'k': k, 'd': list(cam['distortion']), 'width': int(cam['width']),
                'height': int(cam['height'])}

    # ------------------------------------------------------------------ graph → drone
    def _on_cmd_vel(self, msg: TwistStamped) -> None:
        command = conversions.twist_command(msg)
        if not np.all(np.isfinite(command)):
            self.invalid_commands += 1
            self.link.set_command(None)  # hover, and not a fresh command
            return
        self.link.set_command(cmd_vel_to_pcmd(*command))

    def _action(self, action: str) -> None:
        if action == 'reset':
            if not self.link.reset():
                self.get_logger().warning('reset refused: the drone is flying (the bridge never '
                                          'toggles emergency in flight)')
                return
        else:
            getattr(self.link, action)()
        self.get_logger().info(action)

    def _security_reset(self) -> None:
        if not self.link.clear_security_alarm():
            self.get_logger().warning('security_reset refused: the drone is flying (the SECURITY '
                                      'alarm is cleared on the ground only)')
            return
        self.get_logger().info('security_reset: SECURITY alarm cleared by the operator')
        self._publish_diagnostics()

    # ------------------------------------------------------------------ drone → graph
    def _on_security_alarm(self, alarm: SecurityAlarm, _rx_time: float) -> None:
        """Receive thread, right after the offending packet: diagnostics first, then the log."""
        if self._closing or not self.context.ok():
            return
        try:
            self._publish_diagnostics()
            self.get_logger().error(f'SECURITY: {alarm.summary}')
        except Exception:  # noqa: BLE001 - see _on_navdata
            if self.context.ok():
                raise

    def _on_navdata(self, packet: NavdataPacket, _rx_time: float) -> None:
        if self._closing or not self.context.ok():
            return
        try:
            self._publish_navdata(packet)
        except Exception:  # noqa: BLE001 - shutting down: the context went away under the thread
            if self.context.ok():
                raise

    def _publish_navdata(self, packet: NavdataPacket) -> None:
        stamp = self.get_clock().now().to_msg()
        p = self.prefix
        for build, pub, frame in ((bm.imu_msg, self.imu_pub, f'{p}base_link'),
                                  (bm.velocity_msg, self.velocity_pub, f'{p}base_footprint'),
                                  (bm.range_msg, self.sonar_pub, f'{p}sonar'),
                                  (bm.battery_msg, self.battery_pub, f'{p}base_link')):
            if build is bm.imu_msg:
                msg = bm.imu_msg(stamp, frame, packet, self.config.yaw_offset_rad)
            else:
                msg = build(stamp, frame, packet)
            if msg is not None:
                pub.publish(msg)
        state = bm.flight_state_name(packet)
        if state is not None and state != self._last_flight_state:
            self._last_flight_state = state
            self.state_pub.publish(String(data=state))

    def _on_video_frame(self, frame, _rx_time: float) -> None:
        if self._closing or not self.context.ok():
            return
        try:
            self._publish_frame(frame)
        except Exception:  # noqa: BLE001 - see _on_navdata
            if self.context.ok():
                raise

    def _publish_frame(self, frame) -> None:
        stamp = self.get_clock().now().to_msg()
        frame_id = f'{self.prefix}front_camera_optical'
        cam = self.camera
        image = frame.image
        self.info_pub.publish(bm.camera_info_msg(stamp, frame_id, image.shape[1], image.shape[0],
                                                 cam['k'], cam['d']))
        self.image_pub.publish(bm.image_msg(stamp, frame_id, image))

    def _current_link_state(self) -> tuple[str, float]:
        """The link state now and how long the watcher may sleep before it can change [s]."""
        link = self.link
        gap_s = self.config.navdata_gap_s
        with link.lock:
            now = link.clock()
            core = link.core
            age = None if core.last_navdata_at is None else now - core.last_navdata_at
            state = link_state(core.session_started_at is not None, core.link_quality(now), age,
                               gap_s)
        if state in ('ok', 'degraded') and age is not None:
            # next: the instant this silence becomes an interruption (1 ms past it)
            return state, min(max(gap_s - age, 0.0) + 0.001, LINK_WATCH_MAX_SLEEP_S)
        return state, LINK_WATCH_POLL_S

    def _watch_link(self) -> None:
        """Watcher thread: publish the diagnostics at once when ``link_state`` changes."""
        sleep_s = LINK_WATCH_POLL_S
        while not self._watch_stop.wait(sleep_s):
            if self._closing or not self.context.ok():
                return
            try:
                state, sleep_s = self._current_link_state()
                if state != self._published_link_state:
                    self._publish_diagnostics()
            except Exception:  # noqa: BLE001 - see _on_navdata
                if self.context.ok() and not self._closing:
                    raise

    def _publish_diagnostics(self) -> None:
        with self._diag_lock:
            self._publish_diagnostics_locked()

    def _publish_diagnostics_locked(self) -> None:
        status = self.link.status()
        status['invalid_commands'] = self.invalid_commands
        status['drone_ip'] = self.config.drone_ip
        status['ultrasound_freq'] = self.config.ultrasound_freq
        age = status['navdata_age_s']
        state = link_state(bool(status['connected']), float(status['link_quality']),
                           None if age is None else float(age), self.config.navdata_gap_s)
        status['link_state'] = state
        self._published_link_state = state
        if status['security_alarm']:
            # Latched until the operator's security_reset: it outranks every other condition.
            level, message = conversions.ERROR, (
                f'SECURITY: {status["security_reason"]} (bits {status["security_bits"] or "-"}, '
                f'state {status["security_state_word"]}): commanded '
                f'{status["security_commanded"]}; observed {status["security_observed"]}')
        elif state == 'lost':
            level, message = conversions.ERROR, 'no navdata from the drone'
        elif state == 'interrupted':
            level, message = conversions.ERROR, (
                f'navdata interrupted for {float(age or 0.0):.2f} s: link degraded (the session '
                f'is kept until {self.config.session_timeout_s:g} s)')
        elif state == 'degraded':
            level, message = conversions.WARN, 'navdata degraded'
        elif status['hover_timed_out'] and status['commanded_fly']:
            level, message = conversions.WARN, 'no fresh cmd_vel: hovering'
        else:
            level, message = conversions.OK, 'link up'
        self.diag_pub.publish(conversions.diagnostic_array(
            self.get_clock().now().to_msg(),
            [(f'ardrone_bridge {self.get_namespace()}', level, message, status)],
            hardware_id=self.config.drone_ip))

    def destroy_node(self):
        self._closing = True  # the link threads stop publishing before the node goes away
        watch = getattr(self, '_watch_thread', None)
        if watch is not None:
            self._watch_stop.set()
            watch.join(timeout=1.0)
        link = getattr(self, 'link', None)
        if link is not None:
            link.stop()
        locks = getattr(self, 'locks', None)
        if locks is not None:
            locks.release()
        return super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(BridgeNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
