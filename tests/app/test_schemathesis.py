"""Property-based API test: every route, every schemathesis check, a fixed seed.

Each operation is driven through ``APIOperation.as_strategy`` inside one test per generation
mode (valid and invalid requests), so the app's lifespan is owned by a fixture (schemathesis'
lazy pytest loader does not support pytest 9). ``call_and_validate`` without ``checks`` runs
all of them: no 5xx, status codes, content types, headers and bodies as documented, valid
data accepted, invalid data refused, auth enforced. The app requires API keys, so the auth
checks have something to verify; requests carry the bootstrap admin key (every scope).
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.config import SchemathesisConfig
from schemathesis.config._checks import POSITIVE_DATA_ACCEPTANCE_EXPECTED_STATUSES
from schemathesis.core.failures import FailureGroup
from schemathesis.python.asgi import shutdown_lifespans

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN, ADMIN_KEY
from tests.app.modelfactory import build_model

#: Generated requests per operation and generation mode (hypothesis may stop earlier when an
#: operation has fewer distinct requests); the slowest per request get fewer (measured: a
#: retrain starts a worker process, /metrics reads the database, writes fsync).
MAX_EXAMPLES = 44
COSTLY = {"POST /admin/retrain": 10, "GET /metrics": 15, "POST /admin/keys": 20,
          "POST /v1/bridges": 25, "PATCH /v1/bridges/{bridge_id}": 25,
          "GET /v1/bridges/{bridge_id}/speed-limits": 25}
#: Cases each generation mode must reach (both together at least 2000).
MIN_CASES_PER_MODE = 1000
#: A request valid by the JSON schema may still break a rule the schema cannot state: a
#: cross-field bound (a damping std below half the damping ratio, ``since`` before ``until``),
#: the UTC window of a datetime, a server cap (samples x variables), a bridge that does not
#: exist in a body field. Those answer 422 naming the field; 422 is therefore an accepted
#: answer to valid data (schemathesis' default list plus 422). Every other check is as shipped.
VALID_DATA_STATUSES = [*POSITIVE_DATA_ACCEPTANCE_EXPECTED_STATUSES, "422"]


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory: pytest.TempPathFactory) -> Iterator[schemathesis.BaseSchema]:
    root = tmp_path_factory.mktemp("schemathesis")
    build_model(root / "models", "paper-23m", "1")
    app = create_app(Settings(
        database_url=f"sqlite:///{root / 'st.db'}", models_dir=root / "models",
        retrained_models_dir=root / "retrained-models",
        admin_api_key=ADMIN_KEY, require_api_keys=True,
        retrain_target="tests.app.retrainfactory:retrain_small",
        max_exceedance_samples=20_000, onnx_threads=1,
    ))
    config = SchemathesisConfig.from_dict(  # no config file is read
        {"checks": {"positive_data_acceptance": {"expected-statuses": VALID_DATA_STATUSES}}})
    yield schemathesis.openapi.from_asgi("/openapi.json", app, config=config)
    shutdown_lifespans()


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_every_check_holds(api_schema: schemathesis.BaseSchema, mode: GenerationMode) -> None:
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 20, [op.label for op in operations]
    failures: list[str] = []
    count = 0
    for operation in operations:

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(max_examples=COSTLY.get(operation.label, MAX_EXAMPLES), deadline=None,
                  database=None, derandomize=True, suppress_health_check=list(HealthCheck))
        def check(case: schemathesis.Case) -> None:
            nonlocal count
            count += 1
            case.call_and_validate(headers=ADMIN)

        started = time.perf_counter()
        before = count
        try:
            check()
        except Unsatisfiable:
            assert mode is GenerationMode.NEGATIVE, f"{operation.label}: no valid request"
        except (Exception, FailureGroup) as exc:  # every operation's failures are reported
            failures.append(f"{operation.label}: {exc}")
        took = time.perf_counter() - started
        print(f"{mode.value} {operation.label}: {count - before} cases, {took:.1f} s")
    assert not failures, "\n\n".join(failures)
    assert count >= MIN_CASES_PER_MODE, f"{mode.value}: only {count} cases"
