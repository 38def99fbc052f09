"""``collab-uav gains``: LQR gains of the identified model next to the paper's Tables 3 and 4.

Gains are computed in the code convention by ``lqr_design.design_gains`` and shown in the
paper's sign convention and state order (``paper_convention.to_paper_convention``).

Exit codes: 0 ok (every entry within the tolerance), 1 a difference above the tolerance or a
bad model/weights file, 2 bad command-line arguments.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from collab_uav_common.errors import ConfigError
from collab_uav_control.lqr_design import design_gains, load_lqr_weights
from collab_uav_control.model import load_model
from collab_uav_control.paper_convention import AXES, VEHICLES, paper_gains, to_paper_convention

__all__ = ["run", "compute_paper_convention_gains", "main"]

DEFAULT_TOLERANCE = 5e-4


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """ArgumentParser that reports bad arguments as one line and exit code 2."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(message)


def _parser() -> _Parser:
    p = _Parser(
        prog="collab-uav gains",
        description="Print the LQR gains of the identified AR.Drone model next to the "
        "paper's Tables 3 (front) and 4 (rear), in the paper's convention.",
    )
    p.add_argument("--json", action="store_true",
                   help='print only {"front": {"x": [...], ...}, "rear": {...}} '
                        '(paper convention)')
    p.add_argument("--model", type=Path, default=None,
                   help="model YAML (default: config/ardrone_model.yaml)")
    p.add_argument("--weights", type=Path, default=None,
                   help="LQR weights YAML (default: config/lqr.yaml)")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE,
                   help="largest accepted |computed - paper| (default: %(default)g)")
    return p


def compute_paper_convention_gains(
    model_path: Path | None = None, weights_path: Path | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """Design the gains and convert them to the paper's convention: {vehicle: {axis: K}}."""
    gains = design_gains(load_model(model_path), load_lqr_weights(weights_path))
    return {v: {a: to_paper_convention(v, a, gains[v][a]) for a in AXES} for v in VEHICLES}


def _fmt(k: np.ndarray) -> str:
    return "[" + " ".join(f"{x:+.4f}" for x in k) + "]"


def run(argv: Sequence[str]) -> int:
    """Run the subcommand with ``argv`` (without the program/subcommand names)."""
    try:
        args = _parser().parse_args(list(argv))
    except _UsageError as exc:
        print(f"collab-uav gains: error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    if not (args.tolerance >= 0.0):
        print("collab-uav gains: error: --tolerance must be >= 0", file=sys.stderr)
        return 2
    try:
        gains = compute_paper_convention_gains(args.model, args.weights)
    except ConfigError as exc:  # ModelError, LqrDesignError: a bad file, named with its key
        print(f"collab-uav gains: configuration error: {exc}", file=sys.stderr)
        return 2
    table = paper_gains()
    worst = max(float(np.max(np.abs(gains[v][a] - table[v][a]))) for v in VEHICLES for a in AXES)
    if args.json:
        doc = {v: {a: [float(x) for x in gains[v][a]] for a in AXES} for v in VEHICLES}
        print(json.dumps(doc))
        return 0 if worst <= args.tolerance else 1
    print("LQR gains, paper convention (NED/FRD), u = -K x; state order per axis:")
    print("  x, y: [position, velocity, attitude, attitude-rate state]; "
          "z: [height, vertical-speed state]")
    for v in VEHICLES:
        print(f"{v} UAV ({'Table 3' if v == 'front' else 'Table 4, relative model'}):")
        for a in AXES:
            d = float(np.max(np.abs(gains[v][a] - table[v][a])))
            print(f"  {a}: computed {_fmt(gains[v][a])}")
            print(f"     paper    {_fmt(table[v][a])}   max |diff| {d:.1e}")
    verdict = "OK" if worst <= args.tolerance else "ABOVE TOLERANCE"
    print(f"largest absolute difference: {worst:.2e} (tolerance {args.tolerance:g}): {verdict}")
    return 0 if worst <= args.tolerance else 1


def main() -> None:
    """Console entry for running this module directly."""
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
