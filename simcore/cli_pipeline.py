"""Pipeline subcommands of ``python -m simcore``: generate, train, export, study and helpers.

:func:`add_pipeline_commands` registers them on the main parser's subparsers; each sets
``func`` (:func:`dispatch`, returning the exit status, as the main CLI expects) and
``pipeline_handler``: JSON on stdout, errors as one line on stderr and exit status 2.
``python -m simcore.cli_pipeline ...`` runs them on their own.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from simcore.montecarlo.plans import DEFAULT_ENVELOPE, PLANS, PlanSpec
from simcore.montecarlo.schema import DEFAULT_OUTPUTS, PARAMETER_COLUMNS

#: Exit status for every user error.
USAGE_ERROR = 2


def _read_json(path: str) -> Any:
    """The JSON value in ``path``; a ValueError naming the file and the fault otherwise."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON: {exc.msg} at line {exc.lineno}") from exc


def _checked_config(source: str | None) -> dict[str, Any]:
    """The partial passage config at ``source`` (``{}`` without one), validated by simcore.

    ``source`` is a file, inline JSON or ``-`` (stdin), as :func:`simcore.config.load_config`.

    Raises
    ------
    ValueError
        Not a JSON object, or a key outside its allowed range (the message names it).
    """
    from simcore.config import read_config_json, validate_config

    if source is None:
        return {}
    data = read_config_json(source)
    validate_config(data)
    return data


def _envelope(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    envelope = dict(DEFAULT_ENVELOPE)
    for item in items:
        name, _, bounds = item.partition("=")
        low, _, high = bounds.partition(":")
        if name not in PARAMETER_COLUMNS:
            raise ValueError(f"--envelope {item!r}: name must be one of {', '.join(envelope)}")
        try:
            envelope[name] = (float(low), float(high))
        except ValueError:
            raise ValueError(f"--envelope {item!r}: expected NAME=MIN:MAX") from None
    return envelope


def _points(path: str | None) -> tuple[dict[str, float], ...]:
    """Check points of the points plan: a JSON list of objects with the four parameters."""
    if path is None:
        return ()
    data = _read_json(path)
    if not isinstance(data, list) or not all(isinstance(p, dict) for p in data):
        raise ValueError(f"{path} must hold a JSON list of objects")
    try:
        return tuple({name: float(p[name]) for name in PARAMETER_COLUMNS} for p in data)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(
            f"{path}: every point needs numbers {', '.join(PARAMETER_COLUMNS)} ({exc})"
        ) from None


def _columns(text: str, choices: dict[str, tuple[str, ...]] | None = None) -> list[str]:
    if choices and text in choices:
        return list(choices[text])
    return [part.strip() for part in text.split(",") if part.strip()]


def cmd_generate(args: argparse.Namespace) -> dict[str, Any]:
    """Run (or resume) a Monte-Carlo campaign."""
    from simcore.montecarlo.campaign import run_campaign

    base = _checked_config(args.config)
    spec = PlanSpec(
        args.plan,
        args.n_samples,
        args.seed,
        args.design,
        envelope=_envelope(args.envelope),
        points=_points(args.points),
    )
    result = run_campaign(
        spec,
        base,
        Path(args.out),
        workers=args.workers,
        scheduler=args.scheduler,
        progress_bar=not args.no_progress,
    )
    return result.to_dict()


def cmd_stream(args: argparse.Namespace) -> dict[str, Any]:
    """Simulate a monitoring stream of passage requests with measured responses."""
    from simcore.stream import write_stream

    return write_stream(_checked_config(args.config), args.n, args.seed, args.e_factor,
                        Path(args.out), bridge_id=args.bridge_id, workers=args.workers,
                        progress_bar=not args.no_progress)


def cmd_train(args: argparse.Namespace) -> dict[str, Any]:
    """Train the predictive surrogate; print held-out metrics; save the bundle (``.npz``)."""
    from simcore.surrogate.bundle import save_bundle
    from simcore.surrogate.training import train_surrogate

    trained = train_surrogate(
        Path(args.dataset),
        outputs=_columns(args.outputs) if args.outputs else None,
        hyperparameters={"hidden": args.hidden, "index_hidden": args.index_hidden,
                         "variance_hidden": args.variance_hidden},
        test_fraction=args.test_fraction,
        seed=args.seed,
    )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    save_bundle(trained, Path(args.out))
    return {
        "bundle": args.out,
        "features": trained.features,
        "outputs": trained.outputs,
        "metrics": trained.metrics,
        "surrogate_log_std": dict(
            zip(trained.outputs, trained.estimator.surrogate_log_std_.tolist(), strict=True)
        ),
    }


def cmd_export(args: argparse.Namespace) -> dict[str, Any]:
    """Gate a trained bundle on a validation dataset, then write ``model.onnx`` + ``card.json``.

    A bundle that fails the gate is not written (exit status 2, the reasons on stderr).
    """
    from simcore.surrogate.artifact import write_artifact
    from simcore.surrogate.bundle import load_bundle
    from simcore.surrogate.gate import check

    trained = load_bundle(Path(args.bundle))
    gate = None
    if args.gate_dataset:
        gate = check(trained, Path(args.gate_dataset),
                     Path(args.active) if args.active else None)
        if not gate.passed:
            raise ValueError("the model fails the gate: " + "; ".join(gate.reasons))
    target = write_artifact(
        trained, Path(args.models_dir), args.bridge_id, args.version, args.description, gate
    )
    return {"model_dir": str(target), "outputs": trained.outputs,
            "gate": None if gate is None else gate.model_dump(mode="json")}


def cmd_worst_points(args: argparse.Namespace) -> dict[str, Any]:
    """The fresh passages where a bundle's expected displacement is furthest from the truth.

    Writes their parameters as a points-plan file: simulating each over many seeds shows
    whether the surrogate or the one irregularity sample was off.
    """
    from simcore.montecarlo.dataset import read_dataset
    from simcore.surrogate.bundle import load_bundle

    trained = load_bundle(Path(args.bundle))
    dataset = read_dataset(Path(args.dataset))
    x = dataset.matrix(list(PARAMETER_COLUMNS))
    output = trained.outputs.index(args.output)
    truth = dataset.matrix([args.output])[:, 0]
    error = np.abs(trained.predict(x)[:, output] / truth - 1.0)
    worst = np.argsort(error)[::-1][: args.n]
    points = [dict(zip(PARAMETER_COLUMNS, map(float, x[i]), strict=True)) for i in worst]
    Path(args.out).write_text(json.dumps(points, indent=2) + "\n", encoding="utf-8")
    return {"points": points, "abs_rel_error": [float(error[i]) for i in worst]}


def cmd_card_schema(args: argparse.Namespace) -> dict[str, Any]:
    """JSON Schema of the model card (app validates cards with it)."""
    from simcore.surrogate.card import card_json_schema

    schema = card_json_schema()
    if args.out:
        Path(args.out).write_text(json.dumps(schema, indent=2, sort_keys=True) + "\n",
                                  encoding="utf-8")
    return schema


def cmd_study(args: argparse.Namespace) -> dict[str, Any]:
    """Paper section 4.1 (network comparison) and 4.2 (fresh-sample prediction)."""
    from simcore.surrogate.study import StudySettings, run_study

    settings = StudySettings(
        volumes=tuple(int(v) for v in args.volumes.split(",")),
        repetitions=args.repetitions,
        output=args.output,
        seed=args.seed,
        workers=args.workers,
    )
    return run_study(
        Path(args.dataset),
        Path(args.fresh),
        Path(args.out_dir),
        settings,
        scatter_path=Path(args.scatter) if args.scatter else None,
    )


def add_pipeline_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register the pipeline subcommands on ``subparsers``."""
    gen = subparsers.add_parser("generate", help="run or resume a Monte-Carlo campaign")
    gen.add_argument("--plan", choices=PLANS, default="table3")
    gen.add_argument("--n-samples", type=int, required=True)
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--out", required=True, help="dataset CSV (sidecar: same name, .json)")
    gen.add_argument("--config", help="partial passage config shared by all samples: a JSON "
                     "file, inline JSON starting with '{', or - for stdin")
    gen.add_argument("--design", choices=("lhs", "sobol"), default="lhs")
    gen.add_argument(
        "--envelope",
        action="append",
        default=[],
        metavar="NAME=MIN:MAX",
        help="envelope bounds (repeatable), e.g. speed_kmh=200:380",
    )
    gen.add_argument(
        "--points",
        help="points plan: JSON list of {elastic_modulus_pa, damping_ratio, carbody_mass_kg, "
        "speed_kmh}; n-samples / len(points) seeds each",
    )
    gen.add_argument("--workers", type=int, help="local processes (default: all cores)")
    gen.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    gen.add_argument("--no-progress", action="store_true", help="no progress bar")
    gen.set_defaults(func=dispatch, pipeline_handler=cmd_generate)

    stream = subparsers.add_parser(
        "stream", help="monitoring stream: passage requests with measured responses")
    stream.add_argument("config", nargs="?", help="partial passage config (the bridge): a JSON "
                        "file, inline JSON starting with '{', or - for stdin")
    stream.add_argument("--n", type=int, required=True, help="passages")
    stream.add_argument("--seed", type=int, default=0)
    stream.add_argument("--e-factor", type=float, default=1.0,
                        help="true E / the config's E (1: healthy, 0.9: 10 %% loss)")
    stream.add_argument("--bridge-id", default="paper-23m")
    stream.add_argument("--out", required=True, help="JSONL of passage requests")
    stream.add_argument("--workers", type=int, help="local processes (default: all cores)")
    stream.add_argument("--no-progress", action="store_true", help="no progress bar")
    stream.set_defaults(func=dispatch, pipeline_handler=cmd_stream)

    train = subparsers.add_parser("train", help="train the predictive surrogate")
    train.add_argument("dataset")
    train.add_argument("--out", required=True,
                       help="bundle for `export` and `worst-points` (data-only .npz)")
    train.add_argument(
        "--outputs", help=f"comma list (default: those of {','.join(DEFAULT_OUTPUTS)} present)"
    )
    train.add_argument("--hidden", type=int, default=10,
                       help="neurons of the mean network of each bridge response")
    train.add_argument("--index-hidden", type=int, default=3,
                       help="neurons of the mean network of each vehicle index")
    train.add_argument("--variance-hidden", type=int, default=2,
                       help="neurons of each log-variance network")
    train.add_argument("--test-fraction", type=float, default=0.2,
                       help="held-out share: calibrates the surrogate error, gives the metrics")
    train.add_argument("--seed", type=int, default=0)
    train.set_defaults(func=dispatch, pipeline_handler=cmd_train)

    export = subparsers.add_parser("export", help="write model.onnx + card.json")
    export.add_argument("bundle", help="bundle of `train` (.npz)")
    export.add_argument("--bridge-id", required=True)
    export.add_argument("--version", required=True)
    export.add_argument("--models-dir", default="models")
    export.add_argument("--description", default="")
    export.add_argument("--gate-dataset",
                        help="fresh validation dataset: the model is written only if it passes")
    export.add_argument("--active", help="active model directory the candidate must match")
    export.set_defaults(func=dispatch, pipeline_handler=cmd_export)

    worst = subparsers.add_parser("worst-points", help="fresh passages a bundle predicts worst")
    worst.add_argument("bundle", help="bundle of `train` (.npz)")
    worst.add_argument("--dataset", required=True, help="fresh dataset")
    worst.add_argument("--output", default="max_midspan_displacement_m")
    worst.add_argument("--n", type=int, default=5)
    worst.add_argument("--out", required=True, help="points-plan JSON file")
    worst.set_defaults(func=dispatch, pipeline_handler=cmd_worst_points)

    schema = subparsers.add_parser("card-schema", help="JSON Schema of card.json")
    schema.add_argument("--out", help="also write it to this file")
    schema.set_defaults(func=dispatch, pipeline_handler=cmd_card_schema)

    study = subparsers.add_parser("study", help="paper sections 4.1-4.2 network study")
    study.add_argument("--dataset", required=True, help="pool of >= max(volumes) samples")
    study.add_argument("--fresh", required=True, help="100 fresh samples for section 4.2")
    study.add_argument("--scatter", help="scatter-plan dataset")
    study.add_argument("--out-dir", required=True, help="figures and tables go here")
    study.add_argument("--volumes", default=",".join(str(v) for v in range(100, 2001, 100)))
    study.add_argument("--repetitions", type=int, default=10)
    study.add_argument("--output", default="max_midspan_displacement_m")
    study.add_argument("--seed", type=int, default=0)
    study.add_argument("--workers", type=int, help="processes (default: all cores)")
    study.set_defaults(func=dispatch, pipeline_handler=cmd_study)


def dispatch(args: argparse.Namespace) -> int:
    """Run a pipeline subcommand: JSON on stdout, or one error line on stderr and exit 2."""
    try:
        result = args.pipeline_handler(args)
    except (ValueError, KeyError, TypeError, OSError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"error: {' '.join(str(message).split())}", file=sys.stderr)
        return USAGE_ERROR
    json.dump(result, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m simcore.cli_pipeline``."""
    parser = argparse.ArgumentParser(prog="python -m simcore.cli_pipeline")
    add_pipeline_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
