"""The operator of an over-the-wire mission (``collab-uav mission --over-wire``): it takes the
formation off once the simulation runs and lands it at the end, judging both from the emulator's own
flight states. ROS-side: rclpy and the messages are imported when a pilot is made."""
from __future__ import annotations

#: both emulated drones must report ``landed`` this long (wall) after the landing command [s]
LANDING_WAIT_S = 20.0
#: the formation take-off (or landing) is asked again this often until it is taken [s]
REPEAT_S = 1.0
VEHICLES = ('front', 'rear')


class FormationPilot:
    """The operator of an over-the-wire mission: formation take-off once the simulation runs,
    formation landing at the end, each judged from the emulator's own flight states (its
    ``/diagnostics`` values ``<vehicle>.flight_state``), not from the bridges'."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Empty

        from collab_uav_common.ros import qos
        self._empty = Empty
        self.takeoff_pub = node.create_publisher(Empty, '/formation/takeoff', qos.COMMAND)
        self.land_pub = node.create_publisher(Empty, '/formation/land', qos.COMMAND)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 qos.STATE)
        node.create_subscription(DiagnosticArray, '/safety/status', self._on_safety, qos.STATE)
        self.states: dict[str, str | None] = {v: None for v in VEHICLES}
        self.airborne = {v: False for v in VEHICLES}
        self.phase: str | None = None  # the supervisor's formation phase
        self.note = ''
        self.takeoff_taken = False
        self._last_sent: float | None = None

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name != 'ardrone_emulator':
                continue
            values = {kv.key: kv.value for kv in status.values}
            for v in VEHICLES:
                state = values.get(f'{v}.flight_state')
                if state:
                    self.states[v] = state
                    if state in ('hovering', 'flying'):
                        self.airborne[v] = True

    def _on_safety(self, msg) -> None:
        for status in msg.status:
            if status.name == 'safety_supervisor':
                values = {kv.key: kv.value for kv in status.values}
                self.phase = values.get('formation', self.phase)
                self.note = values.get('formation_note', self.note)
                if self.phase in ('taking_off', 'airborne'):
                    self.takeoff_taken = True

    def _due(self) -> bool:
        import time
        now = time.monotonic()
        if self._last_sent is not None and now - self._last_sent < REPEAT_S:
            return False
        self._last_sent = now
        return True

    def step(self, sim_time_s: float) -> None:
        """Ask for the take-off (again, once a second) until the supervisor takes it."""
        if (not self.takeoff_taken and sim_time_s > 0.0
                and all(s == 'landed' for s in self.states.values()) and self._due()):
            self.takeoff_pub.publish(self._empty())

    def both_airborne(self) -> bool:
        return all(self.airborne.values())

    def both_landed(self) -> bool:
        return all(s == 'landed' for s in self.states.values())

    def land(self, spin, timeout_s: float = LANDING_WAIT_S) -> bool:
        """Land the formation; spin (``spin(seconds)``) until both emulated drones report
        ``landed`` (True) or ``timeout_s`` passes (False)."""
        import time
        self._last_sent = None
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self._due():
                self.land_pub.publish(self._empty())
            spin(0.1)
            if self.both_landed() and self.phase in (None, 'idle', 'landing'):
                return True
        return False

    def summary(self) -> dict[str, object]:
        return {'airborne': dict(self.airborne), 'final_states': dict(self.states),
                'supervisor': self.note}
