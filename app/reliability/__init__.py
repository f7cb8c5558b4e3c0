"""Structural reliability through the surrogate (``docs/reliability.md``).

- :mod:`app.reliability.marginals`: physical input distributions and their map from standard
  normal space;
- :mod:`app.reliability.methods`: crude Monte Carlo, FORM, SORM, importance sampling and
  subset simulation on a limit state ``g(u)`` in standard normal space (failure ``g <= 0``);
- :mod:`app.reliability.period`: the probability over a reference period when passages share
  the bridge's state;
- :mod:`app.reliability.sensitivity`: Sobol indices;
- :mod:`app.reliability.targets`: the EN 1990 target reliability indices.

Nothing here knows HTTP or the database; ``app.services.reliability`` wires it to the service.
"""
