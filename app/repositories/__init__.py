"""Repositories: every SQL statement of the services, one module per aggregate.

Functions take a ``Session`` (or, for the monitor inside the passage writer's transaction and
the retrain worker, a ``Connection``) and plain arguments and return ORM rows or plain values;
the caller owns the transaction (commit, rollback). Passages are stored by
:mod:`app.passage_store`, :mod:`app.writer` and :mod:`app.archive`.
"""
