"""The closed-loop test plant: one identified axis of config/ardrone_model.yaml, ZOH-discretised."""
from __future__ import annotations

import numpy as np

from collab_uav_control.lqr_design import discretize_zoh
from collab_uav_control.model import load_model

MODEL = load_model()
TS = MODEL.ts  # [s] the controllers' period (paper Sec. 7.1)


class AxisPlant:
    """One identified axis; reports physical measurements from its state."""

    def __init__(self, axis: str, model=MODEL, ts: float = TS):
        m = model.axis(axis)
        self.axis = axis
        self.ad, self.bd = discretize_zoh(m.A, m.B, ts)
        self.scale = float(m.tf.get('attitude_state_scale', 1.0))
        self.b1 = float(m.tf.get('b1', 0.0))
        self.x = np.zeros(m.n_states)
        self.u = 0.0

    def measure(self) -> dict[str, float]:
        if self.axis == 'z':
            return {'p': self.x[0], 'v': self.x[1] + self.b1 * self.u}
        return {'p': self.x[0], 'v': self.x[1], 'att': self.x[2] * self.scale,
                'rate': self.x[3] * self.scale + self.b1 * self.u}

    def step(self, u: float, pinned: bool = False) -> None:
        """Advance one period; ``pinned`` holds position and velocity (UAV held by the load)."""
        self.u = u
        new = self.ad @ self.x + (self.bd * u).ravel()
        if pinned:
            new[:2] = self.x[:2]
        self.x = new
