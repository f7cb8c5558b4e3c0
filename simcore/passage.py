"""One train passage: ``run_passage(config) -> PassageResult``, dispatching on the train model.

A solver is any callable ``(PassageConfig) -> PassageResult``; each train model has one entry in
:data:`SOLVERS`. Solvers build their bridge side from :mod:`simcore.coupling.bridge_response`
and their result with :func:`simcore.coupling.common.passage_result`.
"""

from __future__ import annotations

from collections.abc import Callable

from threadpoolctl import ThreadpoolController

from simcore.config import PassageConfig
from simcore.coupling.car31 import solve_car31
from simcore.coupling.moving_force import solve_moving_force
from simcore.coupling.sprung_mass import solve_sprung_mass
from simcore.errors import UnsupportedModelError
from simcore.result import PassageResult

__all__ = ["SOLVERS", "PassageResult", "run_passage"]

Solver = Callable[[PassageConfig], PassageResult]

_THREADPOOLS = ThreadpoolController()

#: Solver of each train model.
SOLVERS: dict[str, Solver] = {
    "moving_force": solve_moving_force,
    "sprung_mass": solve_sprung_mass,
    "car31": solve_car31,
}


def run_passage(config: PassageConfig) -> PassageResult:
    """Simulate one passage of ``config.train`` over ``config.bridge``.

    BLAS runs single-threaded inside: the matrices are small, and threaded BLAS on small
    matrices is slower (and fights the Monte-Carlo workers for the cores).

    Raises
    ------
    UnsupportedModelError
        If no solver is installed for ``config.train.model``.
    ConvergenceError
        If the iterative coupling does not converge within ``solver.max_iterations``.
    """
    solver = SOLVERS.get(config.train.model)
    if solver is None:
        raise UnsupportedModelError(
            f"train.model = {config.train.model!r}: no solver installed "
            f"(available: {', '.join(sorted(SOLVERS))})")
    with _THREADPOOLS.limit(limits=1, user_api="blas"):
        return solver(config)
