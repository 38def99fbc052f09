"""The formation safety supervisor of a simulated mission, for ``collab-uav mission``.

``safety_specs(scenario)`` returns the ``safety_supervisor`` process with the packaged
``config/safety_supervisor.yaml`` and the overrides a simulation needs:

* ``use_sim_time`` (header ages on the sim clock; its decision timer stays on the steady clock);
* ``pose_source: mocap``: the simulator always publishes ``/mocap/<uav>/pose`` (motion capture is
  ground truth in the vision scenarios, which is what separation and geofence must judge);
* ``estimator_enabled: false``, in every simulated scenario for now: a motion-capture mission has
  no relative estimator (its missing diagnostics would hold the formation), and in a camera
  mission the relative estimator reports ``DEGRADED: no camera fix yet`` from its start, before
  the simulator's first period; the supervisor acts on that (the startup grace covers only inputs
  never received) and lands the formation before the flight begins (measured in the ``faults``
  scenario). Its wall-clock T_lost (5 s) is also shorter in sim time than a 3 s camera loss when
  the camera graph runs at 0.4x real time. Pass ``estimator=True`` to enable it anyway;
* ``future_tolerance_s: 1.0``: in lockstep the motion capture of a period can reach the
  supervisor before that period's ``/clock`` (0.052-0.063 s, one control period), and on a loaded
  machine its own ``/clock`` subscription lagged the poses' stamps by up to 0.84 s; a pose
  "stamped in the future" holds the formation (partner check) and is ignored by the geofence and
  separation checks, so the real-flight 50 ms bound (case 15) would blind them here;
* ``startup_grace_s: 30`` (the simulator's ``startup_timeout_s``): a simulated flight starts only
  once the simulator has seen every controller, which on a loaded machine took more than the
  packaged 5 s (measured: the controllers' first heartbeats 10 s after the supervisor's start with
  the load average at 5 on two cores; the supervisor then landed the formation before it flew);
* ``link_enabled: false``: a simulation has no ardrone_bridge (``--over-wire`` runs do, and keep
  the packaged default);
* separation bounds from the load: d_min 1.5 m and the load length (config/sim.yaml, 4.0 m) plus
  0.5 m slack; the geofence of the room, [-5, 5] x [-5, 5] x [-0.5, 3] m.

The supervisor's delays are steady (wall) seconds: in a lockstep run faster than real time they
are longer in sim time (docs/safety.md).
"""
from __future__ import annotations

from collections.abc import Mapping

from collab_uav_common.config import config_path
from collab_uav_sim.scenario import Scenario

from collab_uav_tools.bringup import ProcessSpec, executable

SEPARATION_MIN_M = 1.5
SIM_STARTUP_GRACE_S = 30.0  # = the simulator's startup_timeout_s (simulator_node)
SIM_FUTURE_TOLERANCE_S = 1.0
SEPARATION_SLACK_M = 0.5
GEOFENCE_MIN_M = (-5.0, -5.0, -0.5)
GEOFENCE_MAX_M = (5.0, 5.0, 3.0)


def _list(values) -> str:
    return '[' + ','.join(f'{float(v)!r}' for v in values) + ']'


def _param_text(value: object) -> str:
    """A ``--ros-args -p`` value: booleans lower case, lists and tuples as YAML lists."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_param_text(v) for v in value) + ']'
    return str(value)


def load_length_m(scenario: Scenario) -> float:
    """Length [m] of the simulated load (config/sim.yaml and the scenario's ``sim:``)."""
    from collab_uav_sim.sim_setup import scenario_sim_config
    return float(scenario_sim_config(scenario).load.length)


def safety_specs(scenario: Scenario, over_wire: bool = False,
                 estimator: bool = False,
                 overrides: Mapping[str, object] | None = None) -> list[ProcessSpec]:
    """The safety supervisor process for ``scenario`` (one spec, named ``safety_supervisor``).

    ``over_wire``: the mission flies through ardrone_bridge processes (keep the link check);
    ``estimator``: enable the estimator check (camera scenarios only; see the module doc);
    ``overrides``: more parameters, ``name -> value`` (``bool`` as ``true``/``false``, lists as
    ``[a,b]``, anything else by ``str``), given after the ones above so they win, e.g.
    ``{'battery_enabled': False}`` for a "failsafe disabled → no action" control run.
    """
    camera = estimator and scenario.relative_state == 'camera'
    args = ['--params-file', str(config_path('safety_supervisor')),
            '-p', 'use_sim_time:=true',
            '-p', 'pose_source:=mocap',
            '-p', f'estimator_enabled:={"true" if camera else "false"}',
            '-p', f'link_enabled:={"true" if over_wire else "false"}',
            '-p', f'future_tolerance_s:={SIM_FUTURE_TOLERANCE_S}',
            '-p', f'startup_grace_s:={SIM_STARTUP_GRACE_S}',
            '-p', f'separation_min_m:={SEPARATION_MIN_M}',
            '-p', f'separation_max_m:={load_length_m(scenario) + SEPARATION_SLACK_M}',
            '-p', 'geofence_min_m:=' + _list(GEOFENCE_MIN_M),
            '-p', 'geofence_max_m:=' + _list(GEOFENCE_MAX_M)]
    for name, value in (overrides or {}).items():
        args += ['-p', f'{name}:={_param_text(value)}']
    return [ProcessSpec('safety_supervisor', executable('safety_supervisor'), args)]
