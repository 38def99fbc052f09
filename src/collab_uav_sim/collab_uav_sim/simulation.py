"""Simulation facade: n AR.Drones + rigid load, inner loops, flight states and sensors.

One :meth:`Simulation.step` advances one control period (0.065 s by default) with ``substeps``
RK4 steps of the multibody model (:mod:`collab_uav_sim.multibody`, paper eqs. 1–10) and returns
the sensor samples due in that period plus the truth.

Vehicle model (per UAV, REP 103, world ENU, body FLU):

* the cmd_vel fractions drive the identified inner loops (:mod:`collab_uav_sim.inner_loop`); their
  roll/pitch/yaw are the UAV attitude: an ideal (infinitely stiff) attitude controller. This is
  exact for the multibody because the links attach at the UAV centres of mass, so the load exerts
  no torque on a UAV; the motor torques are reported by inverse dynamics (eq. 8, first line);
* thrust along body z keeps the inner-loop vertical speed, compensating the link force:
  ``f h_z = m (g + vz_ref_dot + k (vz_ref - vz)) - F_link,z`` (the link force from the previous
  RK4 stage), so the load's weight and dynamic forces reach the UAVs and are carried by them;
* linear drag in the heading frame, ``-m c (v - wind)`` (x, y), and a tilt-to-force gain ``kappa``
  on the horizontal thrust component, chosen so that a free UAV's speed follows the identified
  ``u = b/(s + a) theta`` exactly: ``c = a`` and ``kappa = b / g`` (docs/simulator.md).

The run is a pure function of configuration and seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from collab_uav_sim.inner_loop import InnerLoop, InnerLoopParams
from collab_uav_sim.multibody import Multibody, MultibodyParams, quat_to_rot
from collab_uav_sim.sensors import (SensorSample, SensorSuite, TruthSnapshot,
                                    quaternion_from_rpy_batch, rotation_from_rpy)
from collab_uav_sim.sim_config import SimConfig


class SimulationError(ValueError):
    """Invalid use of the simulation (unknown UAV name, bad command shape, bad dt)."""


class FlightState(str, Enum):
    """AR.Drone flight states (names as published on ``flight_state``)."""

    LANDED = 'landed'
    TAKING_OFF = 'taking_off'
    HOVERING = 'hovering'
    FLYING = 'flying'
    LANDING = 'landing'
    EMERGENCY = 'emergency'


@dataclass
class Truth:
    """Ground truth at the end of a step (world ENU, body FLU, SI; quaternions xyzw).

    relative_position / relative_yaw: the front UAV in the rear UAV's body frame (first two UAVs if
    they are not named front/rear; None with one UAV).
    """

    time: float
    uav_position: np.ndarray
    uav_velocity: np.ndarray
    uav_acceleration: np.ndarray
    uav_rpy: np.ndarray
    uav_quaternion: np.ndarray
    uav_body_rates: np.ndarray
    uav_torque: np.ndarray
    thrust: np.ndarray
    link_tension: np.ndarray
    load_position: np.ndarray
    load_velocity: np.ndarray
    load_quaternion: np.ndarray
    load_body_rates: np.ndarray
    relative_position: np.ndarray | None
    relative_yaw: float | None
    flight_states: dict[str, str] = field(default_factory=dict)
    link_error: float = 0.0


@dataclass
class StepResult:
    """What one step returns: sim time at its end (s), the samples due in it, the truth."""

    time: float
    samples: list[SensorSample]
    truth: Truth


class Simulation:
    """The simulated world. ``Simulation(config, seed)``; then ``takeoff``/``step``/``land``."""

    def __init__(self, config: SimConfig | None = None, seed: int = 0,
                 inner_loop_params: InnerLoopParams | None = None):
        self.config = config if config is not None else SimConfig()
        self.seed = int(seed)
        self.names = tuple(u.name for u in self.config.uavs)
        self.index = {name: i for i, name in enumerate(self.names)}
        self.n = len(self.names)
        self.loop_params = inner_loop_params or self.config.inner_loop_params()
        self.reset_world()

    # ----------------------------------------------------------------- set-up
    def reset_world(self) -> None:
        """Back to the initial state of the configuration (time 0, same seed)."""
        cfg = self.config
        n = self.n
        veh = cfg.vehicle
        self.mb = Multibody(MultibodyParams(
            uav_mass=np.full(n, veh.mass), load_mass=cfg.load.mass,
            load_inertia=np.array(cfg.load.inertia),
            attachments=np.array([u.attachment for u in cfg.uavs]),
            link_lengths=np.array([u.link_length for u in cfg.uavs]),
            baumgarte_frequency=cfg.physics.baumgarte_frequency,
            baumgarte_damping=cfg.physics.baumgarte_damping))
        self.g = cfg.physics.gravity
        self.h = cfg.substep
        self.mass = np.full(n, veh.mass)
        self.inertia = np.tile(np.array(veh.inertia, float), (n, 1))
        p = self.loop_params
        self.drag = (np.array([p.pitch_to_speed_pole, p.roll_to_speed_pole])
                     if veh.drag == 'model' else np.array(veh.drag, float))
        self.kappa = (np.array([p.pitch_to_speed_gain, p.roll_to_speed_gain]) / self.g
                      if veh.tilt_force_gain == 'model' else np.array(veh.tilt_force_gain, float))
        self.loop = InnerLoop(p, n, self.h, veh.limits)
        self._maps: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._kp = veh.vz_feedback_gain
        self._ki = veh.vz_integral_gain
        self._vz_per_unit = p.vz_gain * float(self.loop.scale[2])   # m/s per unit climb command
        self._kappa_l = (float(self.kappa[0]), float(self.kappa[1]))
        self._drag_l = (float(self.drag[0]), float(self.drag[1]))
        self._f_load = [0.0, 0.0, -cfg.load.mass * self.g]
        self._zero3 = [0.0, 0.0, 0.0]
        self._thrust_l = [0.0] * n
        self.time = 0.0
        self.states = [FlightState.LANDED] * n
        hover = cfg.initial_flight_state == 'hovering'
        yaw = cfg.load.initial_yaw
        q0 = np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
        x0 = np.array([cfg.load.initial_xy[0], cfg.load.initial_xy[1], 0.0])
        xu = self.mb.uav_positions_above_load(x0, q0)
        lift = (veh.takeoff_altitude if hover else 0.0) - float(np.min(xu[:, 2]))
        x0[2] += lift
        xu[:, 2] += lift
        self.y = self.mb.pack(xu, np.zeros((n, 3)), x0, np.zeros(3), q0, np.zeros(3))
        self.loop.reset(yaw=yaw)
        self.motors = np.zeros(n, bool)
        self.anchored = np.ones(n, bool)
        self.wind_gust = np.zeros(3)
        self._wind_rng = np.random.default_rng(np.random.SeedSequence([self.seed & 0xFFFFFFFF,
                                                                       0x817D]))
        self.sensors = SensorSuite(cfg, self.seed)
        self.lam = np.zeros(n)
        self.z_offset = np.zeros(n)
        self._z_offset_l = [0.0] * n
        self.user_cmd = np.zeros((n, 4))
        if hover:
            self.states = [FlightState.HOVERING] * n
            self.motors[:] = True
            self.anchored[:] = False
        self._settle_hover()
        self._snap = self._snapshot(self.time, np.zeros((n, 3)))
        self._prev_rates = self._snap.rates.copy()
        self._torque = np.zeros((n, 3))

    def _inv_mass(self) -> np.ndarray:
        return np.where(self.anchored, 0.0, 1.0 / self.mass)

    def _settle_hover(self) -> None:
        """Start airborne UAVs in equilibrium: set the altitude-loop integral offsets so that the
        thrusts carry the link forces (fixed-point iteration, converges geometrically)."""
        inv_m = self._inv_mass()
        n = self.n
        for _ in range(500):
            self._prepare_stage_inputs(self.h)
            _, lam = self.mb.evaluate(self._forces, 0, self.y, self.lam, inv_m)
            dz = self.mb.last_dz
            z = self.y[0:3 * n].reshape(n, 3)[:, 2]
            z_ref = self.loop.output_matrix(self.loop.z)[:, 8]
            # ki (z_ref + off - z) = -lam dz / m  balances the link force at rest
            new = np.where(self.motors, z - z_ref - lam * dz / (self.mass * self._ki), 0.0)
            done = np.max(np.abs(new - self.z_offset)) < 1e-16
            self.z_offset = new
            self._z_offset_l = new.tolist()
            self.lam = lam
            if done:
                break

    # ---------------------------------------------------------- flight states
    def _idx(self, name: str) -> int:
        if name not in self.index:
            raise SimulationError(f'unknown UAV {name!r} (known: {", ".join(self.names)})')
        return self.index[name]

    def flight_state(self, name: str) -> FlightState:
        """Current flight state of UAV ``name``."""
        return self.states[self._idx(name)]

    def takeoff(self, name: str) -> None:
        """Start the take-off of a landed UAV (ignored in any other state)."""
        i = self._idx(name)
        if self.states[i] is FlightState.LANDED and self.sensors.battery[i] > 0.0:
            self.states[i] = FlightState.TAKING_OFF
            self.motors[i] = True
            self.anchored[i] = False
            # the altitude-loop integral starts empty (it fills with the load's share)
            z_ref = float(self.loop.output_matrix(self.loop.z)[i, 8])
            self.z_offset[i] = float(self.y[3 * i + 2]) - z_ref
            self._z_offset_l = self.z_offset.tolist()

    def land(self, name: str) -> None:
        """Start landing (from taking_off, hovering or flying)."""
        i = self._idx(name)
        if self.states[i] in (FlightState.TAKING_OFF, FlightState.HOVERING, FlightState.FLYING):
            self.states[i] = FlightState.LANDING

    def reset(self, name: str) -> None:
        """AR.Drone reset: toggles emergency while on the ground (ignored in flight)."""
        i = self._idx(name)
        if not self.anchored[i]:
            return
        if self.states[i] is FlightState.EMERGENCY:
            self.states[i] = FlightState.LANDED
        elif self.states[i] is FlightState.LANDED:
            self.states[i] = FlightState.EMERGENCY

    def _effective_commands(self) -> np.ndarray:
        veh = self.config.vehicle
        cmd = np.zeros((self.n, 4))
        for i, st in enumerate(self.states):
            if st in (FlightState.HOVERING, FlightState.FLYING):
                cmd[i] = self.user_cmd[i]
                moving = bool(np.any(np.abs(self.user_cmd[i]) > 1e-9))
                self.states[i] = FlightState.FLYING if moving else FlightState.HOVERING
            elif st is FlightState.TAKING_OFF:
                cmd[i, 2] = min(veh.takeoff_climb_rate / self._vz_per_unit, 1.0)
            elif st is FlightState.LANDING:
                cmd[i, 2] = -min(veh.landing_descent_rate / self._vz_per_unit, 1.0)
        return cmd

    def _update_states_after_substep(self) -> None:
        veh = self.config.vehicle
        xu = self.y[0:3 * self.n].reshape(self.n, 3)
        vu = self.y[3 * self.n:6 * self.n].reshape(self.n, 3)
        z = self.loop.z
        out = self.loop.output_matrix(z)
        changed = False
        changed_cmd = False
        for i in range(self.n):
            st = self.states[i]
            if self.anchored[i]:
                continue
            tilt = math.acos(max(-1.0, min(1.0, math.cos(out[i, 0]) * math.cos(out[i, 1]))))
            if tilt > veh.emergency_tilt and st is not FlightState.EMERGENCY:
                self.states[i] = FlightState.EMERGENCY
                self.motors[i] = False
            # End the climb where the vertical-speed loop will bring the UAV to rest at the
            # take-off altitude (lag of the loop and of the thrust feedback).
            stop = vu[i, 2] * self.loop_params.vz_time_constant
            if st is FlightState.TAKING_OFF and xu[i, 2] + stop >= veh.takeoff_altitude:
                self.states[i] = FlightState.HOVERING
                changed_cmd = True
            if xu[i, 2] <= 0.0 and (st in (FlightState.LANDING, FlightState.EMERGENCY)
                                     or vu[i, 2] < 0.0):
                hard = vu[i, 2] < -1.5
                self.states[i] = (FlightState.EMERGENCY if hard or st is FlightState.EMERGENCY
                                  else FlightState.LANDED)
                self.motors[i] = False
                self.anchored[i] = True
                xu[i, 2] = 0.0
                vu[i] = 0.0
                self.loop.reset(i, yaw=float(out[i, 2]))
                changed = True
            if self.sensors.battery[i] <= 0.0 and st in (FlightState.HOVERING,
                                                         FlightState.FLYING,
                                                         FlightState.TAKING_OFF):
                self.states[i] = FlightState.LANDING
                changed_cmd = True
        if changed:
            self.mb.project(self.y, self._inv_mass())
        if changed or changed_cmd:
            self.loop.set_command(self._effective_commands())

    # ------------------------------------------------------------------ forces
    def _stage_maps(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Matrices giving the inner-loop outputs at t, t + h/2 and t + h from (z, u) at t."""
        key = round(h, 15)
        maps = self._maps.get(key)
        if maps is None:
            loop = self.loop
            ah, bh = loop.transition(0.5 * h)
            a1, b1 = loop.transition(h)
            C, D = loop.C, loop.D
            mz = np.concatenate((C.T, (C @ ah).T, (C @ a1).T), axis=1)
            mu = np.concatenate((D.T, (C @ bh + D).T, (C @ b1 + D).T), axis=1)
            maps = self._maps[key] = (mz, mu)
        return maps

    def _prepare_stage_inputs(self, h: float) -> None:
        """Inner-loop outputs at the three RK4 stage times of the next step of length ``h``."""
        mz, mu = self._stage_maps(h)
        o = (self.loop.z @ mz + self.loop.u @ mu).tolist()     # (n, 27): 3 stages x 9 outputs
        cos, sin = math.cos, math.sin
        geo: list[list[tuple]] = [[], [], []]
        for row in o:
            for s in range(3):
                roll, pitch, yaw = row[9 * s], row[9 * s + 1], row[9 * s + 2]
                cr, cp = cos(roll), cos(pitch)
                # heading-frame body z axis, yaw cos/sin, vz reference, its rate, z reference
                geo[s].append((sin(pitch) * cr, -sin(roll), cp * cr, cos(yaw), sin(yaw),
                               row[9 * s + 6], row[9 * s + 7], row[9 * s + 8]))
        self._stage_geo = geo
        self._stage0 = o
        self._motors_l = self.motors.tolist()
        self._mass_l = self.mass.tolist()
        w = self._wind()
        self._wind_l = (float(w[0]), float(w[1]))

    def _forces(self, stage: int, y: np.ndarray, lam: np.ndarray) -> tuple[list, list, list]:
        """External forces at an RK4 stage: thrust, heading-frame drag, gravity.

        The thrust holds the inner-loop vertical speed with a PI law on the vertical-speed error
        (the integral is ``z_ref - z`` plus a per-UAV offset): the integral action carries the
        load's share of the weight, as the AR.Drone's own altitude loop does, without knowing it.
        """
        n = self.n
        geo = self._stage_geo[stage]
        yl = y[0:6 * n].tolist()
        g = self.g
        kp, ki = self._kp, self._ki
        kx, ky = self._kappa_l
        cx, cy_ = self._drag_l
        wx, wy = self._wind_l
        off = self._z_offset_l
        out = []
        thrust = []
        for i in range(n):
            hx, hy, hz, cy, sy, vz_ref, vz_dot, z_ref = geo[i]
            m = self._mass_l[i]
            z = yl[3 * i + 2]
            vx, vy, vz = yl[3 * n + 3 * i], yl[3 * n + 3 * i + 1], yl[3 * n + 3 * i + 2]
            # thrust direction (heading frame) with the tilt-force gain, rotated to world
            tx_h, ty_h = kx * hx, ky * hy
            tx, ty = cy * tx_h - sy * ty_h, sy * tx_h + cy * ty_h
            if self._motors_l[i]:
                f = m * (g + vz_dot + kp * (vz_ref - vz) + ki * (z_ref + off[i] - z)) / hz
                if f < 0.0:
                    f = 0.0
            else:
                f = 0.0
            thrust.append(f)
            rx, ry = vx - wx, vy - wy
            vhx, vhy = cy * rx + sy * ry, -sy * rx + cy * ry
            dhx, dhy = -m * cx * vhx, -m * cy_ * vhy
            out.append((f * tx + cy * dhx - sy * dhy, f * ty + sy * dhx + cy * dhy,
                        f * hz - m * g))
        self._thrust_l = thrust
        return out, self._f_load, self._zero3

    def _link_dz(self, y: np.ndarray) -> np.ndarray:
        p = self.mb.unpack(y)
        d = p['x_uav'] - p['x_load'] - self.mb.rho @ quat_to_rot(p['q_load']).T
        return d[:, 2]

    def _wind(self) -> np.ndarray:
        w = self.config.physics.wind
        if not w.enabled:
            return np.zeros(3)
        return np.array(w.mean) + self.wind_gust

    def _advance_wind(self, h: float) -> None:
        w = self.config.physics.wind
        if not w.enabled:
            return
        a = math.exp(-h / w.gust_time_constant)
        s = w.gust_sigma * math.sqrt(1.0 - a * a)
        self.wind_gust[:2] = a * self.wind_gust[:2] + s * self._wind_rng.standard_normal(2)

    # ------------------------------------------------------------------- step
    def step(self, commands: dict[str, np.ndarray] | None = None, dt: float | None = None
             ) -> StepResult:
        """Advance one control period (or ``dt`` s) with the given cmd_vel fractions.

        Parameters
        ----------
        commands:
            UAV name → [linear.x, linear.y, linear.z, angular.z] fractions in [-1, 1]
            (ardrone_autonomy convention). UAVs not named keep their previous command.
        dt:
            Step length, s (default ``physics.control_period``); split into substeps of at most
            the configured substep.
        """
        for name, cmd in (commands or {}).items():
            c = np.asarray(cmd, dtype=float).reshape(-1)
            if c.size != 4:
                raise SimulationError(f'command for {name!r} must have 4 entries, got {c.size}')
            self.user_cmd[self._idx(name)] = np.nan_to_num(c, nan=0.0)
        period = self.config.physics.control_period if dt is None else float(dt)
        if not (math.isfinite(period) and period > 0.0):
            raise SimulationError(f'dt must be positive, got {dt}')
        n_sub = max(1, int(round(period / self.config.substep)))
        h = period / n_sub
        samples: list[SensorSample] = []
        self.loop.set_command(self._effective_commands())
        sensing = any(self.sensors.enabled.values())
        for _ in range(n_sub):
            inv_m = self._inv_mass()
            self._prepare_stage_inputs(h)
            k1, lam1 = self.mb.evaluate(self._forces, 0, self.y, self.lam, inv_m)
            if sensing:
                snap0 = self._snapshot(self.time, k1[3 * self.n:6 * self.n].reshape(self.n, 3))
                if self._snap.time < snap0.time:
                    samples += self.sensors.sample(self._snap, snap0)
                self._snap = snap0
            # Projection once per control period: Baumgarte keeps the drift of a few RK4 steps
            # at ~1e-10 m, the projection then removes it.
            y_new, lam, _ = self.mb.rk4_step(self.y, h, self._forces, inv_m, lam1, k1=k1,
                                             project=False)
            self.y = y_new
            self.lam = lam
            self.loop.step(h)
            self.time += h
            self._advance_wind(h)
            self.sensors.discharge(~self.anchored, h)
            self._update_states_after_substep()
        self.mb.project(self.y, self._inv_mass())
        # End-of-step snapshot (accelerations at the new state) and the last samples.
        self._prepare_stage_inputs(h)
        k_end, self.lam = self.mb.evaluate(self._forces, 0, self.y, self.lam, self._inv_mass())
        snap1 = self._snapshot(self.time, k_end[3 * self.n:6 * self.n].reshape(self.n, 3))
        samples += self.sensors.sample(self._snap, snap1)
        # Inverse dynamics of the ideal attitude controller (eq. 8, first line).
        rate_dot = (snap1.rates - self._prev_rates) / period
        jw = self.inertia * snap1.rates
        self._torque = self.inertia * rate_dot + np.cross(snap1.rates, jw)
        self._prev_rates = snap1.rates.copy()
        self._snap = snap1
        samples.sort(key=lambda s: s.stamp)
        return StepResult(self.time, samples, self.truth(snap1))

    # ------------------------------------------------------------------ truth
    def _snapshot(self, t: float, acc: np.ndarray) -> TruthSnapshot:
        """Truth at the current grid point; uses the outputs of the last
        :meth:`_prepare_stage_inputs` (which must be for the current inner-loop state)."""
        n = self.n
        rpy, rates = [], []
        cos, sin = math.cos, math.sin
        for row in self._stage0:
            roll, pitch = row[0], row[1]
            droll, dpitch, dyaw = row[3], row[4], row[5]
            cr, sr, cp, sp = cos(roll), sin(roll), cos(pitch), sin(pitch)
            rpy.append(row[0:3])
            # Euler-angle rates to body rates (ZYX)
            rates.append((droll - sp * dyaw, cr * dpitch + sr * cp * dyaw,
                          -sr * dpitch + cr * cp * dyaw))
        acc = np.where(self.anchored[:, None], 0.0, acc)
        return TruthSnapshot(t, self.y[0:3 * n].reshape(n, 3).copy(),
                             self.y[3 * n:6 * n].reshape(n, 3).copy(), acc,
                             np.array(rpy), np.array(rates), ~self.anchored)

    def truth(self, snap: TruthSnapshot | None = None) -> Truth:
        """Ground truth now (see :class:`Truth`)."""
        s = snap or self._snap
        p = self.mb.unpack(self.y)
        rpy = s.rpy.copy()
        quat = quaternion_from_rpy_batch(rpy)
        rel_pos, rel_yaw = None, None
        if self.n >= 2:
            f = self.index.get('front', 0)
            r = self.index.get('rear', 1 if f != 1 else 0)
            R_r = rotation_from_rpy(rpy[r:r + 1])[0]
            rel_pos = R_r.T @ (s.pos[f] - s.pos[r])
            rel_yaw = (rpy[f, 2] - rpy[r, 2] + math.pi) % (2 * math.pi) - math.pi
        rpy_wrapped = rpy.copy()
        rpy_wrapped[:, 2] = (rpy[:, 2] + math.pi) % (2 * math.pi) - math.pi
        return Truth(
            time=s.time, uav_position=s.pos.copy(), uav_velocity=s.vel.copy(),
            uav_acceleration=s.acc.copy(), uav_rpy=rpy_wrapped, uav_quaternion=quat,
            uav_body_rates=s.rates.copy(), uav_torque=self._torque.copy(),
            thrust=np.array(self._thrust_l),
            link_tension=-self.lam * self.mb.params.link_lengths,
            load_position=p['x_load'].copy(), load_velocity=p['v_load'].copy(),
            load_quaternion=p['q_load'].copy(), load_body_rates=p['omega_load'].copy(),
            relative_position=rel_pos, relative_yaw=rel_yaw,
            flight_states={nm: st.value for nm, st in zip(self.names, self.states)},
            link_error=float(np.max(np.abs(self.mb.constraint_violation(self.y)))))
