"""Monitoring with measured passages: residuals, drift tests and the bridge's learnt state.

- :mod:`app.monitoring.residuals`: z of a measured response against one passage's predictive
  distribution and the sensor noise;
- :mod:`app.monitoring.cusum`: the two-sided CUSUM drift test on z;
- :mod:`app.monitoring.posterior`: the grid posterior of E and damping;
- :mod:`app.monitoring.monitor`: the per-service state (in memory and in the database).
"""
