"""``collab-uav sweep``: many missions side by side, each on its own DDS domain, and their summary.

``collab-uav sweep --scenario S --seeds 1-100 [--set key=value ...] --jobs N --out DIR`` flies one
``collab-uav mission`` subprocess per (parameter point, seed) into its own run folder under DIR
(``DIR/seed-0001`` or ``DIR/<key=value,...>/seed-0001``: mission.json and metrics.json as a single
mission writes them, plus the derived scenario YAML when ``--set`` changed it), then writes
``DIR/summary.json``, ``summary.md`` and ``summary.png``: every figure of metrics.json as median
and 5-95 % interval per parameter point. A run that fails is reported, not fatal; a second call
resumes (a run with metrics.json and status 0 in mission.json is not flown again); Ctrl-C stops
the missions in flight (their folders stay unfinished) and leaves every finished run intact
(status 130).

Domains come from :class:`DomainAllocator`: one lock file per id on this host, and an id whose DDS
ports are bound by anyone is skipped, so two sweeps (or a sweep and a hand-started graph) never
share one. ``--scheduler ADDRESS`` sends each mission to a Dask distributed worker instead of the
local pool; each worker flies on its own host (LOCALHOST discovery) with its own allocator.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import errno
import fcntl
import itertools
import json
import math
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from collab_uav_tools.common import OneLineParser, UsageError, parse_or_report

PROG = 'collab-uav sweep'

#: Domain ids a sweep may use: the Linux-safe DDS range (ports below the ephemeral ones).
DEFAULT_DOMAINS = range(1, 102)

#: Fast DDS (RTPS) ports of domain d: 7400 + 250 d + offsets below 250 (PB, DG; discovery and user
#: traffic of each participant), so a domain is in use when any UDP port of its block is bound.
RTPS_PORT_BASE, RTPS_DOMAIN_GAIN = 7400, 250

#: Files of a run folder sent back from a worker that does not share DIR (the bag stays there).
RESULT_FILES_MAX_BYTES = 2_000_000


class SweepError(RuntimeError):
    """A sweep cannot start (bad key, bad seeds, no free domain): one-line reason."""


# ------------------------------------------------------------------------------ command line

def parse_seeds(text: str) -> list[int]:
    """``1-100``, ``1,3,5`` or ``1-5,10``: non-negative seeds in the given order, each once."""
    seeds: list[int] = []
    for part in text.split(','):
        part = part.strip()
        if not part:
            raise SweepError(f'--seeds {text!r}: empty item')
        lo_text, dash, hi_text = part.partition('-')
        try:
            lo = int(lo_text)
            hi = int(hi_text) if dash else lo
        except ValueError:
            raise SweepError(f'--seeds {text!r}: {part!r} is not N or N-M (non-negative '
                             'integers)') from None
        if lo < 0 or hi < lo:
            raise SweepError(f'--seeds {text!r}: {part!r} is not an ascending range of '
                             'non-negative integers')
        if hi - lo > 1_000_000:
            raise SweepError(f'--seeds {text!r}: more than a million seeds')
        seeds.extend(s for s in range(lo, hi + 1) if s not in seeds)
    return seeds


def _split_top_level(text: str) -> list[str]:
    """Split on commas outside brackets and braces: ``[1,2],[3,4]`` is two values."""
    parts, depth, current = [], 0, ''
    for ch in text:
        if ch in '[{':
            depth += 1
        elif ch in ']}':
            depth -= 1
        if ch == ',' and depth == 0:
            parts.append(current)
            current = ''
        else:
            current += ch
    parts.append(current)
    return parts


def parse_set(text: str) -> tuple[str, list[Any]]:
    """``key=value`` or ``key=a,b,c`` (a grid): the dotted key and its values, each parsed as
    YAML (``3`` an int, ``0.5`` a float, ``true`` a bool, ``[3.0,0,0]`` a list, else text)."""
    import yaml
    key, eq, values = text.partition('=')
    key = key.strip()
    if not eq or not key:
        raise SweepError(f'--set {text!r}: expected key=value or key=a,b,c')
    if any(not part for part in key.split('.')):
        raise SweepError(f'--set {text!r}: malformed key {key!r}')
    parsed = []
    for item in _split_top_level(values):
        if not item.strip():
            raise SweepError(f'--set {text!r}: empty value')
        try:
            parsed.append(yaml.safe_load(item))
        except yaml.YAMLError:
            raise SweepError(f'--set {text!r}: {item!r} is not a YAML value') from None
    return key, parsed


# ------------------------------------------------------------------------ scenario keys

def _sim_key_error(parts: list[str]) -> str | None:
    """Why ``sim.<parts>`` is not a key of config/sim.yaml (None when it is one)."""
    from collab_uav_sim.sim_config import SimConfig
    node: Any = SimConfig()
    for i, part in enumerate(parts):
        where = 'sim.' + '.'.join(parts[:i + 1])
        if i == 0 and part == 'source':
            return f'{where} is not a sim.yaml key'
        if i == 0 and part == 'uavs':
            names = [u.name for u in node.uavs]
            rest = parts[1:]
            if len(rest) != 2 or rest[0] not in names:
                return f'{where}: use sim.uavs.NAME.FIELD with NAME one of {", ".join(names)}'
            fields = [f.name for f in dataclasses.fields(node.uavs[0]) if f.name != 'name']
            if rest[1] not in fields:
                return f'sim.uavs.{rest[0]}.{rest[1]} is not a UAV key ({", ".join(fields)})'
            return None
        if not dataclasses.is_dataclass(node):
            return f'{where}: {".".join(parts[:i])} is a value, not a section'
        fields = [f.name for f in dataclasses.fields(node) if f.name != 'source']
        if part not in fields:
            return f'{where} is not a sim.yaml key (here: {", ".join(fields)})'
        node = getattr(node, part)
    return None


def check_key(key: str, data: dict[str, Any]) -> None:
    """Raise :class:`SweepError` unless ``key`` is a dotted path of the scenario schema
    (collab_uav_sim.scenario) that ``data``, the scenario's YAML, can take."""
    from collab_uav_sim.scenario import SCENARIO_SCHEMA
    # the key sets come from the scenario's own schema: one source of truth for what a key is
    fields = SCENARIO_SCHEMA.fields
    TOP_KEYS = frozenset(fields)  # noqa: N806
    INITIAL_KEYS = frozenset(fields['initial'].schema.fields)  # noqa: N806
    REFERENCE_KEYS = frozenset(fields['references'].schema.item.fields)  # noqa: N806
    parts = key.split('.')
    top = parts[0]
    if top == 'seed':
        raise SweepError(f'--set {key}: the seed is set by --seeds')
    if top not in TOP_KEYS:
        raise SweepError(f'--set {key}: unknown scenario key {top!r} (keys: '
                         f'{", ".join(sorted(TOP_KEYS - {"seed"}))})')
    rest = parts[1:]
    if top in ('sim',):
        if not rest:
            raise SweepError(f'--set {key}: name a key inside sim (sim.SECTION.KEY)')
        why = _sim_key_error(rest)
        if why:
            raise SweepError(f'--set {key}: {why}')
    elif top == 'initial':
        if len(rest) != 1 or rest[0] not in INITIAL_KEYS:
            raise SweepError(f'--set {key}: unknown key '
                             f'(initial.{"|".join(sorted(INITIAL_KEYS))})')
    elif top in ('references', 'relative_references'):
        items = data.get(top) if isinstance(data.get(top), list) else []
        if not rest:
            return
        if not rest[0].isdigit() or int(rest[0]) >= len(items):
            raise SweepError(f'--set {key}: {top} has items 0-{len(items) - 1}')
        if len(rest) > 2 or (len(rest) == 2 and rest[1] not in REFERENCE_KEYS):
            raise SweepError(f'--set {key}: unknown key ({top}.N.'
                             f'{"|".join(sorted(REFERENCE_KEYS))})')
    elif top in ('relative_reference_m', 'front_reference_filter_tau_s',
                 'rear_reference_filter_tau_s'):
        size = {'relative_reference_m': 3, 'front_reference_filter_tau_s': 4}.get(top, 3)
        if len(rest) > 1 or (rest and (not rest[0].isdigit() or int(rest[0]) >= size)):
            raise SweepError(f'--set {key}: {top} has items 0-{size - 1}')
    elif top == 'paper':
        if len(rest) > 1:
            raise SweepError(f'--set {key}: paper takes paper.KEY')
    elif rest:
        raise SweepError(f'--set {key}: {top} is a value, not a section')


def apply_override(data: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` (checked by :func:`check_key`) of scenario YAML ``data``."""
    parts = key.split('.')
    if parts[0] == 'sim' and len(parts) == 4 and parts[1] == 'uavs':
        sim = data.setdefault('sim', {})
        uavs = sim.setdefault('uavs', [])
        for uav in uavs:
            if isinstance(uav, dict) and uav.get('name') == parts[2]:
                uav[parts[3]] = value
                return
        uavs.append({'name': parts[2], parts[3]: value})  # merged by name into sim.yaml's
        return
    node: Any = data
    for part in parts[:-1]:
        if isinstance(node, list):
            node = node[int(part)]
            continue
        if part not in node or node[part] is None:
            defaults = {'relative_reference_m': [3.5, 0.0, 0.0],
                        'front_reference_filter_tau_s': [0.0] * 4,
                        'rear_reference_filter_tau_s': [0.0] * 3}
            node[part] = copy.deepcopy(defaults.get(part, {}))
        node = node[part]
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


# ----------------------------------------------------------------------------------- plan

@dataclass(frozen=True)
class RunSpec:
    """One mission of a sweep: where it goes and what it flies."""

    name: str                 # run folder, relative to DIR
    seed: int
    parameters: tuple[tuple[str, Any], ...]
    scenario: str             # scenario name or file when the run flies it unchanged
    scenario_yaml: str | None  # the derived scenario (written as RUN/<stem>.yaml) otherwise
    stem: str                 # the scenario's name (metrics.json carries it)
    duration_s: float | None


def _label(value: Any) -> str:
    text = json.dumps(value, separators=(',', ':')) if not isinstance(value, str) else value
    return text.replace('/', '_').replace(' ', '')


def point_name(parameters: tuple[tuple[str, Any], ...]) -> str:
    """Folder of a parameter point: ``key=value,key2=value2`` (empty without --set)."""
    return ','.join(f'{k}={_label(v)}' for k, v in parameters)


def make_plan(scenario: str, seeds: list[int], sets: list[tuple[str, list[Any]]],
              duration_s: float | None = None) -> list[RunSpec]:
    """Every run of the sweep, grid points in --set order, seeds within each point.

    Keys are checked here, before anything starts; values are checked by each run's mission
    (a bad one fails that run, reported in the summary)."""
    import yaml
    from collab_uav_common.config import config_dir, load_yaml
    from collab_uav_common.errors import ConfigError

    from collab_uav_sim.scenario import scenario_path
    try:
        path = scenario_path(scenario)
        data = load_yaml(path)
    except ConfigError as err:
        raise SweepError(str(err)) from None
    if not isinstance(data, dict):
        raise SweepError(f'{path}: not a scenario mapping')
    keys = [k for k, _ in sets]
    if len(set(keys)) != len(keys):
        raise SweepError('--set: a key is given twice (give one key=a,b,c)')
    for key in keys:
        check_key(key, data)
    # A scenario given as a file travels with each run (a Dask worker may not see the file).
    named = path.parent.resolve() == (config_dir() / 'scenarios').resolve()
    runs = []
    for values in itertools.product(*[v for _, v in sets]):
        parameters = tuple(zip(keys, values, strict=True))
        derived = None
        if not parameters and not named:
            derived = path.read_text()
        elif parameters:
            doc = copy.deepcopy(data)
            for key, value in parameters:
                apply_override(doc, key, value)
            derived = (f'# {path.name} with {PROG} --set ' + ' '.join(
                f'{k}={_label(v)}' for k, v in parameters) + '\n'
                + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
        point = point_name(parameters)
        for seed in seeds:
            name = f'seed-{seed:04d}' if not point else f'{point}/seed-{seed:04d}'
            runs.append(RunSpec(name, seed, parameters, scenario, derived, path.stem,
                                duration_s))
    return runs


def spec_to_dict(spec: RunSpec) -> dict[str, Any]:
    return dataclasses.asdict(spec)


def spec_from_dict(data: dict[str, Any]) -> RunSpec:
    data = dict(data)
    data['parameters'] = tuple(tuple(p) for p in data['parameters'])
    return RunSpec(**data)


def run_finished(run_dir: Path) -> bool:
    """A finished run: metrics.json and status 0 in mission.json (never flown again)."""
    try:
        mission = json.loads((run_dir / 'mission.json').read_text())
    except (OSError, ValueError):
        return False
    return (run_dir / 'metrics.json').is_file() and isinstance(mission, dict) \
        and mission.get('status') == 0


# --------------------------------------------------------------------------------- domains

def bound_udp_ports() -> set[int]:
    """UDP ports bound on this host (IPv4 and IPv6), from /proc/net; empty where unreadable."""
    ports: set[int] = set()
    for table in ('/proc/net/udp', '/proc/net/udp6'):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if len(fields) > 1 and ':' in fields[1]:
                ports.add(int(fields[1].rsplit(':', 1)[1], 16))
    return ports


def domain_in_use(domain: int, ports: set[int] | None = None) -> bool:
    """Whether any DDS participant on this host has bound a port of ``domain``."""
    ports = bound_udp_ports() if ports is None else ports
    base = RTPS_PORT_BASE + RTPS_DOMAIN_GAIN * domain
    return any(base <= p < base + RTPS_DOMAIN_GAIN for p in ports)


def default_lock_dir() -> Path:
    return Path(os.environ.get('COLLAB_UAV_LOCK_DIR')
                or Path(tempfile.gettempdir()) / 'collab-uav-domains')


class DomainAllocator:
    """Hands out ROS domain ids that nobody on this host uses: each held id is an exclusive
    ``flock`` on ``<lock_dir>/domain-<id>.lock`` (the kernel drops it when its holder dies, so
    a crashed sweep leaves nothing stale), and ids whose DDS ports are bound are skipped (a
    graph started by hand or by another tool). One per sweep, or per Dask task on a worker."""

    def __init__(self, ids=DEFAULT_DOMAINS, lock_dir: Path | None = None,
                 exclude: tuple[int, ...] = ()):
        self.ids = [i for i in ids if i not in exclude]
        self.lock_dir = Path(lock_dir) if lock_dir is not None else default_lock_dir()
        self._held: dict[int, int] = {}  # id -> file descriptor holding its lock
        self._next = 0

    def acquire(self) -> int | None:
        """A free id, locked until :meth:`release` (None when every id is busy)."""
        self.lock_dir.mkdir(parents=True, exist_ok=True)
        ports = bound_udp_ports()
        for k in range(len(self.ids)):
            domain = self.ids[(self._next + k) % len(self.ids)]
            if domain in self._held or domain_in_use(domain, ports):
                continue
            fd = os.open(self.lock_dir / f'domain-{domain}.lock', os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as err:
                os.close(fd)
                if err.errno in (errno.EWOULDBLOCK, errno.EACCES):
                    continue
                raise
            self._held[domain] = fd
            self._next = (self._next + k + 1) % len(self.ids)  # round robin: let DDS settle
            return domain
        return None

    def release(self, domain: int) -> None:
        fd = self._held.pop(domain, None)
        if fd is not None:
            os.close(fd)  # closing drops the flock

    def release_all(self) -> None:
        for domain in list(self._held):
            self.release(domain)


def parse_domains(text: str) -> list[int]:
    ids = parse_seeds(text.replace(' ', ''))
    if any(i > 232 for i in ids):
        raise SweepError(f'--domains {text!r}: ROS domain ids end at 232')
    return ids


# ---------------------------------------------------------------------------------- flying

def prepare_run_dir(spec: RunSpec, run_dir: Path) -> str:
    """Empty ``run_dir`` of an unfinished attempt and write the derived scenario; returns the
    --scenario argument of the run's mission."""
    if run_dir.exists():
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True)
    if spec.scenario_yaml is None:
        return spec.scenario
    path = run_dir / f'{spec.stem}.yaml'  # the file's stem is the scenario's name in the bag
    path.write_text(spec.scenario_yaml)
    return str(path)


def mission_command(spec: RunSpec, scenario_arg: str, run_dir: Path, domain: int) -> list[str]:
    from collab_uav_tools.bringup import GraphError, executable
    try:
        collab_uav = executable('collab-uav')
    except GraphError as err:
        raise SweepError(str(err)) from None
    command = [*collab_uav, 'mission', '--scenario', scenario_arg,
               '--seed', str(spec.seed), '--out', str(run_dir), '--domain-id', str(domain),
               '--quiet', '--no-plots']
    if spec.duration_s is not None:
        command += ['--duration', repr(float(spec.duration_s))]
    return command


def mission_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain)
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def start_mission(spec: RunSpec, run_dir: Path, domain: int,
                  die_with_parent: bool = True) -> subprocess.Popen:
    """The run's ``collab-uav mission`` in a session of its own (the sweep forwards Ctrl-C once)
    that dies with the sweep (``die_with_parent``: a preexec_fn, so only from a single-threaded
    caller, not a Dask worker's thread); its output goes to RUN/sweep.log."""
    from collab_uav_tools.bringup import _die_with_parent
    scenario_arg = prepare_run_dir(spec, run_dir)
    log = open(run_dir / 'sweep.log', 'wb')
    try:
        return subprocess.Popen(mission_command(spec, scenario_arg, run_dir, domain),
                                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                env=mission_env(domain), start_new_session=True,
                                preexec_fn=_die_with_parent if die_with_parent else None)
    finally:
        log.close()


def failure_reason(run_dir: Path, returncode: int | None) -> str:
    """One line: the mission's last error line, else its exit status."""
    try:
        lines = (run_dir / 'sweep.log').read_text(errors='replace').splitlines()
    except OSError:
        lines = []
    for line in reversed(lines):
        if 'error' in line.lower():
            return line.strip()[:300]
    return f'mission exit status {returncode}'


def _record(spec: RunSpec, run_dir: Path, returncode: int | None, wall_s: float,
            domain: int | None, host: str) -> dict[str, Any]:
    ok = run_finished(run_dir)
    record = {'run': spec.name, 'seed': spec.seed, 'status': 0 if ok else (returncode or 1),
              'wall_s': round(wall_s, 3), 'domain': domain, 'host': host}
    if not ok:
        record['error'] = failure_reason(run_dir, returncode)
    (run_dir / 'sweep-run.json').write_text(json.dumps(record, indent=2) + '\n')
    return record


def fly_on_worker(spec_data: dict[str, Any], out_dir: str, token: str, sweep_id: str,
                  domains: list[int] | None) -> dict[str, Any]:
    """A Dask task: fly one run on this worker's host with this host's domain allocator.

    When the worker sees the client's DIR (the token file matches: one machine, or a shared
    file system) the run is flown there; otherwise into a scratch folder on the worker, and the
    run folder's small files come back (the bag stays on the worker: ``worker_run_dir``)."""
    spec = spec_from_dict(spec_data)
    out = Path(out_dir)
    try:
        shared = (out / '.sweep-token').read_text() == token
    except OSError:
        shared = False
    run_dir = (out / spec.name if shared else
               Path(tempfile.gettempdir()) / 'collab-uav-sweep' / sweep_id / spec.name)
    allocator = DomainAllocator(domains if domains else DEFAULT_DOMAINS,
                                exclude=_own_domain())
    start = time.monotonic()
    domain = allocator.acquire()
    while domain is None:  # every id busy on this host: wait for one
        time.sleep(1.0)
        domain = allocator.acquire()
    try:
        proc = start_mission(spec, run_dir, domain, die_with_parent=False)
        returncode = proc.wait()
    finally:
        allocator.release(domain)
    record = _record(spec, run_dir, returncode, time.monotonic() - start, domain,
                     socket.gethostname())
    result: dict[str, Any] = {'record': record, 'shared': shared}
    if not shared:
        result['worker_run_dir'] = str(run_dir)
        result['files'] = collect_run_files(run_dir)
    return result


def collect_run_files(run_dir: Path) -> dict[str, bytes]:
    """The run folder's small files (not the bag), relative path → bytes."""
    files = {}
    for path in sorted(run_dir.rglob('*')):
        rel = path.relative_to(run_dir)
        if path.is_file() and rel.parts[0] != 'bag' and \
                path.stat().st_size <= RESULT_FILES_MAX_BYTES:
            files[rel.as_posix()] = path.read_bytes()
    return files


def write_run_files(run_dir: Path, files: dict[str, bytes]) -> None:
    if run_dir.exists():
        shutil.rmtree(run_dir)
    for rel, data in files.items():
        target = run_dir / rel
        if '..' in Path(rel).parts or Path(rel).is_absolute():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)


def _own_domain() -> tuple[int, ...]:
    own = os.environ.get('ROS_DOMAIN_ID', '')
    return (int(own),) if own.isdigit() else ()


# -------------------------------------------------------------------------------- progress

class ProgressLine:
    """Runs done, failures, running, estimated time left: one line, redrawn on a terminal."""

    def __init__(self, total: int, skipped: int, parallel: int, quiet: bool = False):
        self.total, self.skipped, self.parallel = total, skipped, max(1, parallel)
        self.done = self.failed = self.running = 0
        self.walls: list[float] = []
        self.start = time.monotonic()
        self.quiet = quiet
        self._tty = sys.stderr.isatty()
        self._last = ''
        self._last_print = 0.0

    def finished(self, record: dict[str, Any]) -> None:
        self.done += 1
        self.walls.append(record.get('wall_s') or 0.0)
        if record['status'] != 0:
            self.failed += 1
            self.print_line(f'run {record["run"]} failed: {record.get("error", "")}')
        self.show(force=True)

    def eta_s(self) -> float | None:
        if not self.walls:
            return None
        left = self.total - self.skipped - self.done
        return left * (sum(self.walls) / len(self.walls)) / self.parallel

    def line(self) -> str:
        eta = self.eta_s()
        left = ('estimating time left' if eta is None else
                f'about {_duration(eta)} left')
        return (f'sweep: {self.skipped + self.done}/{self.total} done ({self.skipped} before), '
                f'{self.failed} failed, {self.running} running, {left}')

    def show(self, force: bool = False) -> None:
        if self.quiet:
            return
        now = time.monotonic()
        line = self.line()
        if not force and (line == self._last and now - self._last_print < 10.0):
            return
        if not force and not self._tty and now - self._last_print < 5.0:
            return
        self._last, self._last_print = line, now
        if self._tty:
            print('\r\033[K' + line, end='', file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def print_line(self, text: str) -> None:
        if self._tty and not self.quiet:
            print('\r\033[K', end='', file=sys.stderr)
        print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._tty and not self.quiet:
            print(file=sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f'{seconds} s'
    if seconds < 3600:
        return f'{seconds // 60} min {seconds % 60:02d} s'
    return f'{seconds // 3600} h {seconds % 3600 // 60:02d} min'


# ---------------------------------------------------------------------------------- pools

def fly_local(todo: list[RunSpec], out: Path, jobs: int, allocator: DomainAllocator,
              progress: ProgressLine) -> list[dict[str, Any]]:
    """Fly ``todo`` ``jobs`` at a time; on Ctrl-C, SIGINT to every mission in flight (each stops
    its graph and closes its bag), wait for them, and re-raise KeyboardInterrupt."""
    pending = deque(todo)
    running: dict[subprocess.Popen, tuple[RunSpec, int, float]] = {}
    records = []
    host = socket.gethostname()
    try:
        while pending or running:
            while pending and len(running) < jobs:
                domain = allocator.acquire()
                if domain is None:
                    if not running:
                        raise SweepError('no free ROS domain id on this host (see --domains)')
                    break
                spec = pending.popleft()
                running[start_mission(spec, out / spec.name, domain)] = \
                    (spec, domain, time.monotonic())
            progress.running = len(running)
            for proc in [p for p in running if p.poll() is not None]:
                spec, domain, started = running.pop(proc)
                allocator.release(domain)
                record = _record(spec, out / spec.name, proc.returncode,
                                 time.monotonic() - started, domain, host)
                records.append(record)
                progress.running = len(running)
                progress.finished(record)
            progress.show()
            time.sleep(0.2)  # polling the children: nothing here measures time
    except BaseException:
        _stop_all(running)
        raise
    finally:
        allocator.release_all()
    return records


def _stop_all(running: dict[subprocess.Popen, tuple[RunSpec, int, float]]) -> None:
    """Ctrl-C each mission in flight once, as a terminal would; kill what outlives 60 s."""
    for proc in running:
        if proc.poll() is None:
            try:
                proc.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + 60.0
    for proc in running:
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        except KeyboardInterrupt:  # a second Ctrl-C: stop waiting politely
            for other in running:
                if other.poll() is None:
                    os.killpg(other.pid, signal.SIGKILL)
            raise


def fly_dask(todo: list[RunSpec], out: Path, scheduler: str, progress: ProgressLine,
             domains: list[int] | None) -> list[dict[str, Any]]:
    """Send each run to a Dask distributed worker; copy back what a worker without DIR sends."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SweepError('--scheduler needs Dask distributed (pip install distributed)') from None
    try:
        client = Client(scheduler, timeout='30s')
    except (OSError, TimeoutError) as err:
        raise SweepError(f'cannot reach the Dask scheduler at {scheduler}: {err}') from None
    token = secrets.token_hex(16)  # a worker that reads it back sees this DIR
    sweep_id = secrets.token_hex(6)
    records = []
    futures = []
    try:
        (out / '.sweep-token').write_text(token)
        futures = [client.submit(fly_on_worker, spec_to_dict(spec), str(out.resolve()), token,
                                 sweep_id, domains, key=f'collab-uav-sweep-{sweep_id}-{spec.name}',
                                 pure=False, retries=0) for spec in todo]
        by_key = {f.key: spec for f, spec in zip(futures, todo, strict=True)}
        threads = sum(client.nthreads().values()) or 1
        progress.parallel = threads
        progress.running = min(len(todo), threads)
        progress.show(force=True)
        for future in as_completed(futures):
            spec = by_key[future.key]
            try:
                result = future.result()
                record = result['record']
                if not result['shared']:
                    write_run_files(out / spec.name, result['files'])
                    record = dict(record, worker_run_dir=result['worker_run_dir'])
                    (out / spec.name / 'sweep-run.json').write_text(
                        json.dumps(record, indent=2) + '\n')
            except Exception as err:  # noqa: BLE001 - the worker's error is this run's failure
                record = {'run': spec.name, 'seed': spec.seed, 'status': 1,
                          'error': f'worker failed: {type(err).__name__}: {err}'[:300],
                          'wall_s': None}
            records.append(record)
            progress.running = max(0, min(progress.running, len(todo) - len(records)))
            progress.finished(record)
    except BaseException:
        client.cancel(futures)  # not yet started runs are dropped; running ones finish there
        raise
    finally:
        client.close()
        (out / '.sweep-token').unlink(missing_ok=True)
    return records


# -------------------------------------------------------------------------------- summary

def flatten_figures(metrics: dict[str, Any], prefix: str = '') -> dict[str, float | None]:
    """Every figure of metrics.json as ``dotted.key → number`` (None where the run has none;
    text, flags and the paper's table number are not figures)."""
    out: dict[str, float | None] = {}
    for key in sorted(metrics):
        value = metrics[key]
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flatten_figures(value, name + '.'))
        elif name == 'paper_table' or isinstance(value, (bool, str)):
            continue
        elif value is None or isinstance(value, (int, float)):
            out[name] = None if value is None or not math.isfinite(value) else float(value)
    return out


def distribution(values: list[float]) -> dict[str, float | None]:
    """Median and 5-95 % interval (linear interpolation between order statistics)."""
    import numpy as np
    if not values:
        return {'median': None, 'p5': None, 'p95': None}
    arr = np.asarray(values, dtype=float)
    p5, median, p95 = np.percentile(arr, [5.0, 50.0, 95.0])
    return {'median': float(median), 'p5': float(p5), 'p95': float(p95)}


def summarize(plan: list[RunSpec], out: Path, scenario: str, seeds: list[int]
              ) -> dict[str, Any]:
    """summary.json from the run folders on disk: the same however the runs were flown."""
    points: dict[tuple, dict[str, Any]] = {}
    failures = []
    for spec in plan:
        point = points.setdefault(spec.parameters, {
            'parameters': dict(spec.parameters), 'folder': point_name(spec.parameters) or '.',
            'runs': 0, 'finished': 0, 'failed': 0, 'paper_table': None, '_values': {}})
        point['runs'] += 1
        run_dir = out / spec.name
        if not run_finished(run_dir):
            try:
                record = json.loads((run_dir / 'sweep-run.json').read_text())
            except (OSError, ValueError):
                continue  # never flown (an interrupted sweep): not a failure
            point['failed'] += 1
            failures.append({'run': spec.name, 'seed': spec.seed,
                             'parameters': dict(spec.parameters),
                             'status': record.get('status'), 'error': record.get('error')})
            continue
        try:
            metrics = json.loads((run_dir / 'metrics.json').read_text())
        except (OSError, ValueError) as err:
            point['failed'] += 1
            failures.append({'run': spec.name, 'seed': spec.seed,
                             'parameters': dict(spec.parameters), 'status': None,
                             'error': f'unreadable metrics.json: {err}'})
            continue
        point['finished'] += 1
        point['paper_table'] = point['paper_table'] or metrics.get('paper_table')
        for name, value in flatten_figures(metrics).items():
            point['_values'].setdefault(name, []).append(value)
    result_points = []
    for point in points.values():
        values = point.pop('_values')
        point['figures'] = {}
        for name in sorted(values):
            numbers = [v for v in values[name] if v is not None]
            point['figures'][name] = dict(distribution(numbers), n=len(numbers),
                                          missing=len(values[name]) - len(numbers))
        result_points.append(point)
    return {'scenario': scenario, 'seeds': seeds,
            'parameters': [k for k, _ in plan[0].parameters] if plan else [],
            'runs': len(plan), 'finished': sum(p['finished'] for p in result_points),
            'failed': len(failures), 'failures': failures, 'points': result_points,
            'interval': [5, 95]}


def paper_value(figure: str, table: int | None) -> float | None:
    """The paper's number for a figure of metrics.json (Tables 5-7 and section 7 text)."""
    from collab_uav_tools.report import PAPER_FRONT, PAPER_RELATIVE
    parts = figure.split('.')
    if table is None or len(parts) != 3:
        return None
    group, axis, name = parts
    if group == 'relative':
        index = {'settling_time_s': 0, 'max_error_m': 1, 'rms_error_m': 2}.get(name)
        row = PAPER_RELATIVE.get(table, {}).get(axis)
    elif group == 'front':
        index = {'settling_time_s': 0, 'overshoot_m': 1}.get(name)
        row = PAPER_FRONT.get(table, {}).get(axis)
    else:
        return None
    return None if index is None or row is None else row[index]


def _num(value: float | None) -> str:
    return '—' if value is None else f'{value:.4g}'


def summary_markdown(summary: dict[str, Any]) -> str:
    lines = [f'# Sweep: {summary["scenario"]}', '',
             f'{summary["runs"]} runs (seeds {_seed_text(summary["seeds"])}'
             + (f'; parameters {", ".join(summary["parameters"])}' if summary['parameters']
                else '') + f'): {summary["finished"]} finished, {summary["failed"]} failed. '
             'Each figure of metrics.json as median and 5–95 % interval over the finished runs '
             '(n of them have the figure), beside the paper\'s number where it has one.', '']
    for point in summary['points']:
        title = point_name(tuple(point['parameters'].items())) or 'scenario as is'
        table = point.get('paper_table')
        lines += [f'## {title}', '',
                  f'{point["finished"]} of {point["runs"]} runs finished, {point["failed"]} failed'
                  + (f'; paper: Table {table}.' if table else '.'), '',
                  '| figure | median | 5 % | 95 % | n | paper |', '|---|---|---|---|---|---|']
        for name, fig in point['figures'].items():
            lines.append(f'| {name} | {_num(fig["median"])} | {_num(fig["p5"])} | '
                         f'{_num(fig["p95"])} | {fig["n"]} | {_num(paper_value(name, table))} |')
        lines.append('')
    if summary['failures']:
        lines += ['## Failed runs', '', '| run | status | error |', '|---|---|---|']
        for f in summary['failures']:
            lines.append(f'| {f["run"]} | {f["status"]} | {str(f["error"]).replace("|", "/")} |')
        lines.append('')
    return '\n'.join(lines)


def _seed_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))) and len(seeds) > 2:
        return f'{seeds[0]}-{seeds[-1]}'
    return ','.join(map(str, seeds))


#: The figures summary.png shows: the paper's Tables 5-7 (relative) and section 7 text (front).
PLOT_FIGURES = [f'relative.{a}.{n}' for n in ('settling_time_s', 'max_error_m', 'rms_error_m')
                for a in 'xyz'] + [f'front.{a}.{n}' for n in ('settling_time_s', 'overshoot_m')
                                   for a in 'xyz']


def summary_plot(summary: dict[str, Any], out: Path, plan: list[RunSpec]) -> Path:
    """summary.png: per figure, the distribution over seeds of each parameter point (box of the
    quartiles and median, whiskers at 5 and 95 %, one dot per run), the paper's number as a
    dashed line."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    values: dict[tuple[int, str], list[float]] = {}
    point_index = {tuple(sorted(p['parameters'].items())): i
                   for i, p in enumerate(summary['points'])}
    for spec in plan:
        run_dir = out / spec.name
        if not run_finished(run_dir):
            continue
        try:
            figures = flatten_figures(json.loads((run_dir / 'metrics.json').read_text()))
        except (OSError, ValueError):
            continue
        i = point_index[tuple(sorted(spec.parameters))]
        for name in PLOT_FIGURES:
            if figures.get(name) is not None:
                values.setdefault((i, name), []).append(figures[name])
    shown = [n for n in PLOT_FIGURES if any((i, n) in values for i in point_index.values())]
    labels = [point_name(tuple(p['parameters'].items())) or summary['scenario']
              for p in summary['points']]
    cols = 3
    rows = max(1, math.ceil(len(shown) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows), squeeze=False)
    rng = np.random.default_rng(0)  # fixed jitter: the same picture for the same runs
    for ax, name in zip(axes.flat, shown, strict=False):
        data = [values.get((i, name), []) for i in range(len(labels))]
        positions = [i + 1 for i, d in enumerate(data) if d]
        ax.boxplot([d for d in data if d], positions=positions, widths=0.5, whis=(5, 95),
                   showfliers=False)
        for pos, d in zip(positions, [d for d in data if d], strict=True):
            ax.plot(pos + rng.uniform(-0.12, 0.12, len(d)), d, '.', color='tab:blue',
                    alpha=0.6, ms=4)
        tables = {p.get('paper_table') for p in summary['points']} - {None}
        paper = paper_value(name, next(iter(tables))) if len(tables) == 1 else None
        if paper is not None:
            ax.axhline(paper, color='tab:red', ls='--', lw=1.0, label='paper')
            ax.legend(fontsize=7, loc='best')
        ax.set_title(name, fontsize=9)
        ax.set_xticks(range(1, len(labels) + 1))
        ax.set_xticklabels(labels, fontsize=7, rotation=20 if len(labels) > 1 else 0)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(shown):]:
        ax.axis('off')
    fig.suptitle(f'{summary["scenario"]}: {summary["finished"]} runs; box: quartiles and '
                 'median, whiskers: 5-95 %, dots: runs', fontsize=11)
    fig.tight_layout()
    path = out / 'summary.png'
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def write_summary(plan: list[RunSpec], out: Path, scenario: str, seeds: list[int],
                  plot: bool = True) -> dict[str, Any]:
    summary = summarize(plan, out, scenario, seeds)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    (out / 'summary.md').write_text(summary_markdown(summary))
    if plot:
        summary_plot(summary, out, plan)
    return summary


# ------------------------------------------------------------------------------------ run

def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog=PROG,
        description='Fly a scenario for many seeds (and a grid of scenario values) side by side, '
                    'each mission on its own ROS domain, and summarize every figure of merit.')
    parser.add_argument('--scenario', default='step_x', metavar='NAME|FILE',
                        help='scenario name in config/scenarios/ or a YAML file (default step_x)')
    parser.add_argument('--seeds', default='1', metavar='LIST',
                        help='seeds: 1-100, 1,3,5 or 1-5,10 (default 1)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE[,VALUE...]',
                        dest='sets', help='scenario key (dotted path into the scenario YAML, '
                        'e.g. duration_s, initial.height_m, sim.load.mass) and its value; a list '
                        'of values makes a parameter grid; repeatable')
    parser.add_argument('--jobs', type=int, default=2, metavar='N',
                        help='missions flown at once (default 2)')
    parser.add_argument('--out', metavar='DIR', help='sweep folder (default '
                        'runs/sweep-<scenario>-<UTC time>)')
    parser.add_argument('--duration', type=float, metavar='S',
                        help="sim seconds of every run (default: the scenario's duration_s)")
    parser.add_argument('--domains', metavar='LIST', help='ROS domain ids the sweep may use '
                        '(default 1-101; a worker of --scheduler uses its own host\'s free ones)')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='Dask distributed scheduler (tcp://host:8786): fly each run on a '
                        'worker instead of the local pool')
    parser.add_argument('--no-plot', action='store_true', help='no summary.png')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    return parser


def _error(message: str) -> int:
    print(f'{PROG}: error: {message}', file=sys.stderr)
    return 2


def run(argv: list[str]) -> int:
    args, status = parse_or_report(build_parser(), argv)
    if args is None:
        return status
    try:
        seeds = parse_seeds(args.seeds)
        sets = [parse_set(s) for s in args.sets]
        if args.jobs < 1:
            raise SweepError('--jobs must be >= 1')
        if args.duration is not None and not args.duration > 0:
            raise SweepError('--duration must be > 0')
        domains = parse_domains(args.domains) if args.domains else None
        plan = make_plan(args.scenario, seeds, sets, args.duration)
    except (SweepError, UsageError) as err:
        return _error(str(err))
    stem = plan[0].stem
    if args.out:
        out = Path(args.out)
    else:
        from datetime import datetime, timezone
        out = Path('runs') / f'sweep-{stem}-{datetime.now(timezone.utc):%Y%m%dT%H%M%SZ}'
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / 'sweep.json').write_text(json.dumps({
            'scenario': args.scenario, 'seeds': seeds, 'set': args.sets,
            'duration_s': args.duration, 'runs': [spec.name for spec in plan]}, indent=2) + '\n')
    except OSError as err:
        return _error(f'cannot write to {out}: {err}')
    todo = [spec for spec in plan if not run_finished(out / spec.name)]
    parallel = args.jobs
    where = f'Dask scheduler {args.scheduler}' if args.scheduler else f'{args.jobs} at a time'
    print(f'sweep {stem}: {len(plan)} runs ({len(plan) - len(todo)} finished before), '
          f'{len(todo)} to fly, {where}; output {out}', file=sys.stderr, flush=True)
    progress = ProgressLine(len(plan), len(plan) - len(todo), parallel, args.quiet)
    progress.show(force=True)
    try:
        if not todo:
            records = []
        elif args.scheduler:
            records = fly_dask(todo, out, args.scheduler, progress, domains)
        else:
            allocator = DomainAllocator(domains if domains else DEFAULT_DOMAINS,
                                        exclude=_own_domain())
            records = fly_local(todo, out, args.jobs, allocator, progress)
    except KeyboardInterrupt:
        progress.close()
        print(f'{PROG}: interrupted: finished runs kept in {out}; run the same command again '
              'to fly the rest', file=sys.stderr)
        return 130
    except (SweepError, OSError) as err:
        progress.close()
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 1
    progress.close()
    summary = write_summary(plan, out, stem, seeds, plot=not args.no_plot)
    print(f'summary: {out / "summary.json"}, {out / "summary.md"}'
          + ('' if args.no_plot else f', {out / "summary.png"}') + f' ({summary["finished"]} '
          f'finished, {summary["failed"]} failed; flew {len(records)} now)', file=sys.stderr)
    return 0 if summary['failed'] == 0 and summary['finished'] == len(plan) else 1
