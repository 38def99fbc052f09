"""The emulator's loop: one simulation flown by the emulated drones on the wall clock.

:class:`EmulatorRunner` flies ONE :class:`~collab_uav_sim.simulation.Simulation` (every UAV: the
load couples them) with the drones' commands in real time on its own thread, hands each sensor
sample to its drone at the sample's stamp, starts and stops the
:class:`~collab_uav_emulator.wire.EmulatorWire` thread, and streams the camera vehicle's rendered
front camera as PaVE-wrapped H.264 (libx264 Baseline, IDR with SPS/PPS every 15 frames) through
the wire. :class:`TruthRecord` is what it hands to its observer after each step.

Imports threading, time (the steady clock), numpy, :mod:`collab_uav_emulator.drone`,
:mod:`collab_uav_emulator.wire` and :mod:`collab_uav_emulator.errors` (the video encoder and the
geometry only when a camera is set): no rclpy; ``emulator_node.py`` adds the ROS side.
"""
from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from collab_uav_emulator.drone import EmulatedDrone
from collab_uav_emulator.errors import EmulatorError
from collab_uav_emulator.wire import EmulatorWire

__all__ = ['EmulatorRunner', 'TruthRecord']


@dataclass(frozen=True)
class TruthRecord:
    """What the runner hands to its observer after each step (for ROS publishing)."""

    time: float
    truth: object
    samples: list
    flight_states: dict[str, str]


class EmulatorRunner:
    """One :class:`~collab_uav_sim.simulation.Simulation` flown by emulated drones on the wall
    clock.

    The simulation is stepped one control period ahead of the wall clock (step k runs when the
    wall clock reaches t_{k-1}) with the latest commands of the drones; every sensor sample is
    handed to its drone when the wall clock reaches its stamp, so navdata shows each sample at
    its own time (200 Hz IMU in full mode).

    Args:
        sim: the simulation (all its UAVs; those without an emulated drone get zero commands).
        drones: the emulated drones (``config.name`` = a simulated UAV).
        wire: the sockets (None: no network, for tests that call the drones directly).
        on_step: called after each step with a :class:`TruthRecord` (simulator thread).
        on_sample: called with each released sample (mocap for publishing) (simulator thread).
        camera: optional ``(vehicle_name, renderer, rate_hz, seed)``: render that UAV's front
            camera and stream it as PaVE H.264 on its video port.
        start_condition: the simulation stays at t = 0 until this returns True (polled);
            ``on_idle`` is called every ``idle_period_s`` meanwhile.
        clock: steady clock [s].
    """

    def __init__(self, sim, drones: list[EmulatedDrone], wire: EmulatorWire | None = None,
                 on_step: Callable[[TruthRecord], None] | None = None,
                 on_sample: Callable[[object], None] | None = None,
                 camera: tuple[str, object, float, int] | None = None,
                 start_condition: Callable[[], bool] | None = None,
                 on_idle: Callable[[], None] | None = None, idle_period_s: float = 0.25,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.start_condition = start_condition
        self.on_idle = on_idle
        self.idle_period_s = idle_period_s
        self.sim = sim
        self.drones = drones
        self.by_name = {d.config.name: d for d in drones}
        for name in self.by_name:
            if name not in sim.names:
                raise EmulatorError(f'{name!r} is not a simulated UAV ({", ".join(sim.names)})')
        self.wire = wire
        self.lock = wire.lock if wire is not None else threading.Lock()
        self.on_step = on_step
        self.on_sample = on_sample
        self.clock = clock
        self.commands = {n: np.zeros(4) for n in sim.names}
        self._pending: list = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.t0: float | None = None
        self.t_end: float | None = None
        self.steps = 0
        self.late_steps = 0
        self.camera = None
        if camera is not None:
            from ardrone_bridge.video import PaveVideoEncoder
            name, renderer, rate_hz, seed = camera
            if name not in self.by_name:
                raise EmulatorError(f'camera vehicle {name!r} has no emulated drone')
            self.camera = {'name': name, 'renderer': renderer, 'period': 1.0 / float(rate_hz),
                           'next': 0.0, 'rng': np.random.default_rng([int(seed), 7]),
                           'encoder': PaveVideoEncoder(renderer.width, renderer.height,
                                                       fps=max(1, int(round(rate_hz)))),
                           'index': drones.index(self.by_name[name]), 'frames': 0}

    def start(self) -> None:
        if self.wire is not None:
            self.wire.start()
        self._thread = threading.Thread(target=self._loop, name='emulator-sim', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
        if self.wire is not None:
            self.wire.stop()

    def sim_now(self) -> float:
        """Wall time since the start mapped to sim time [s] (frozen once the runner stopped)."""
        if self.t0 is None:
            return 0.0
        now = self.clock() - self.t0
        return now if self.t_end is None else min(now, self.t_end)

    def _loop(self) -> None:
        while self.start_condition is not None and not self._stop.is_set():
            if self.start_condition():
                break
            with self.lock:  # watchdogs and take-off/land requests still run on the ground
                for name, drone in self.by_name.items():
                    control = drone.control(self.clock(), self.sim.flight_state(name).value)
                    if control.actions:
                        self._pending_actions = getattr(self, '_pending_actions', [])
                        self._pending_actions += [(name, a) for a in control.actions]
            if self.on_idle is not None:
                self.on_idle()
            self._stop.wait(self.idle_period_s)
        for name, action in getattr(self, '_pending_actions', []):
            getattr(self.sim, action)(name)
        self.t0 = self.clock()
        ts = self.sim.config.physics.control_period
        while not self._stop.is_set():
            now_sim = self.sim_now()
            self._release(now_sim)
            if now_sim >= self.sim.time:  # time to compute the next period
                if now_sim > self.sim.time + ts:
                    self.late_steps += 1
                self.step_once(self.clock())
            self._render_camera(now_sim)
            next_sample = self._pending[0].stamp if self._pending else math.inf
            wake = min(self.sim.time, next_sample, self._camera_next())
            self._stop.wait(min(max(wake - self.sim_now(), 0.0), 0.005))
        self.t_end = self.sim.time

    def step_once(self, now: float) -> TruthRecord:
        """One control period: drones' watchdogs and commands in, physics, samples queued."""
        with self.lock:
            for name, drone in self.by_name.items():
                control = drone.control(now, self.sim.flight_state(name).value)
                for action in control.actions:
                    getattr(self.sim, action)(name)
                self.commands[name] = control.command
        result = self.sim.step(self.commands)
        self.steps += 1
        self._pending.extend(result.samples)
        self._pending.sort(key=lambda s: s.stamp)
        states = {n: self.sim.flight_state(n).value for n in self.sim.names}
        record = TruthRecord(result.time, result.truth, result.samples, states)
        if self.on_step is not None:
            self.on_step(record)
        return record

    def _release(self, now_sim: float) -> None:
        released = []
        while self._pending and self._pending[0].stamp <= now_sim:
            released.append(self._pending.pop(0))
        if not released:
            return
        with self.lock:
            for sample in released:
                drone = self.by_name.get(sample.uav)
                if drone is not None and sample.sensor != 'mocap':
                    drone.observe(sample.sensor, sample.data)
        if self.on_sample is not None:
            for sample in released:
                self.on_sample(sample)

    def _camera_next(self) -> float:
        return self.camera['next'] if self.camera is not None else math.inf

    def _render_camera(self, now_sim: float) -> None:
        cam = self.camera
        if cam is None or now_sim < cam['next'] or self.wire is None:
            return
        cam['next'] = max(cam['next'] + cam['period'], now_sim)
        if self.wire.video_client_count(cam['index']) == 0:
            return
        from collab_uav_common.geometry import rotation_from_quaternion
        truth = self.sim.truth()
        names = list(self.sim.names)
        rear = names.index(cam['name'])
        front = names.index('front') if 'front' in names and names.index('front') != rear else (
            1 - rear if len(names) > 1 else rear)
        result = cam['renderer'].render_from_poses(
            truth.uav_position[rear], rotation_from_quaternion(truth.uav_quaternion[rear]),
            truth.uav_position[front], rotation_from_quaternion(truth.uav_quaternion[front]),
            rng=cam['rng'])
        frames_bytes = cam['encoder'].encode(result.image, int(round(now_sim * 1000.0)))
        if not frames_bytes:
            return
        is_idr = frames_bytes[0][30] == 1  # PaVE frame_type at offset 30: 1 = IDR
        cam['frames'] += len(frames_bytes)
        self.wire.send_video(cam['index'], frames_bytes, is_idr)
