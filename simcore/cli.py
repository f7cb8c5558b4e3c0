"""Command line: ``python -m simcore defaults|modes|passage CONFIG`` (JSON on stdout).

``CONFIG`` is a JSON file, inline JSON (``'{"speed_kmh": 350}'``) or ``-`` for stdin; every key
and its range is in docs/config.md. A config that cannot be read or validated, or names a train
model without a solver, exits with status 2 and one line on stderr; a solver that does not
converge exits with status 1.
The Monte-Carlo / surrogate commands come from :mod:`simcore.cli_pipeline` when installed.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import sys
from collections.abc import Sequence

from simcore.config import ConfigError, load_config, read_config_json, validate_config
from simcore.errors import ConvergenceError, UnsupportedModelError

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
#: Help text of every ``CONFIG`` argument.
CONFIG_HELP = ("passage config, possibly partial: a JSON file, inline JSON starting with '{', "
               "or - for stdin (keys: docs/config.md)")


def _defaults(args: argparse.Namespace) -> int:
    data = read_config_json(args.config) if args.config else {}
    print(json.dumps(validate_config(data).model_dump(mode="json"), indent=2))
    return 0


def _modes(args: argparse.Namespace) -> int:
    from simcore.bridge import BridgeModel
    from simcore.coupling.bridge_response import acceleration_cutoff_hz

    config = load_config(args.config)
    bridge = BridgeModel(config.bridge)
    modes = bridge.modes(config.solver.n_modes)
    out = {"frequencies_hz": modes.by_kind(), "n_modes": int(modes.frequencies_hz.size),
           "acceleration_cutoff_hz": acceleration_cutoff_hz(bridge)}
    print(json.dumps(out))
    return 0


def _passage(args: argparse.Namespace) -> int:
    from simcore.passage import run_passage
    from simcore.result_files import plot_displacement, save_histories

    config = load_config(args.config)
    result = run_passage(config)
    summary = result.summary()
    if args.save_histories:
        summary["histories_file"] = str(save_histories(result, args.save_histories))
    if args.plot:
        summary["plot_file"] = str(plot_displacement(result, args.plot))
    print(json.dumps(summary))
    return 0


OWN_COMMANDS = ("defaults", "modes", "passage")


def build_parser(*, include_pipeline: bool = True) -> argparse.ArgumentParser:
    """The ``simcore`` argument parser with every installed sub-command.

    ``include_pipeline=False`` leaves out the pipeline commands (their import is heavy), which
    :func:`main` does when the command is one of :data:`OWN_COMMANDS`.
    """
    parser = argparse.ArgumentParser(prog="python -m simcore",
                                     description="Train-bridge dynamics of bridgesafe.")
    sub = parser.add_subparsers(dest="command", required=True)
    p_defaults = sub.add_parser(
        "defaults", help="the full passage config: every key at its default, or CONFIG's value")
    p_defaults.add_argument("config", nargs="?", help=CONFIG_HELP)
    p_defaults.set_defaults(func=_defaults)
    p_modes = sub.add_parser("modes", help="natural frequencies of the bridge, by kind")
    p_modes.add_argument("config", help=CONFIG_HELP)
    p_modes.set_defaults(func=_modes)
    p_pass = sub.add_parser("passage", help="simulate one passage, print the indices")
    p_pass.add_argument("config", help=CONFIG_HELP)
    p_pass.add_argument("--save-histories", metavar="FILE.npz", help="write time histories")
    p_pass.add_argument("--plot", metavar="FILE.png", help="plot mid-span displacement")
    p_pass.set_defaults(func=_passage)
    if include_pipeline and importlib.util.find_spec("simcore.cli_pipeline") is not None:
        importlib.import_module("simcore.cli_pipeline").add_pipeline_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    own = bool(argv) and argv[0] in OWN_COMMANDS
    args = build_parser(include_pipeline=not own).parse_args(argv)
    try:
        return int(args.func(args))
    except (ConfigError, UnsupportedModelError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ConvergenceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
