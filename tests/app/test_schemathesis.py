"""Property-based API test: no generated request may produce a 5xx (admin routes included).

Operations are driven through ``APIOperation.as_strategy`` inside one test, so the
app's lifespan is owned by a fixture (schemathesis' lazy pytest loader does not
support pytest 9).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.python.asgi import shutdown_lifespans

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN, ADMIN_KEY
from tests.app.modelfactory import build_model

#: Generated requests per operation and generation mode.
MAX_EXAMPLES = 30


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory: pytest.TempPathFactory) -> Iterator[schemathesis.BaseSchema]:
    root = tmp_path_factory.mktemp("schemathesis")
    build_model(root / "models", "paper-23m", "1")
    app = create_app(Settings(
        database_url=f"sqlite:///{root / 'st.db'}", models_dir=root / "models",
        retrained_models_dir=root / "retrained-models",
        admin_api_key=ADMIN_KEY, retrain_target="tests.app.retrainfactory:retrain_small",
        max_exceedance_samples=20_000, onnx_threads=1,
    ))
    yield schemathesis.openapi.from_asgi("/openapi.json", app)
    shutdown_lifespans()


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_no_server_errors(api_schema: schemathesis.BaseSchema, mode: GenerationMode) -> None:
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 14, [op.label for op in operations]
    for operation in operations:

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(max_examples=MAX_EXAMPLES, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        def check(case: schemathesis.Case) -> None:
            case.call_and_validate(headers=ADMIN, checks=[not_a_server_error])

        try:
            check()
        except Unsatisfiable:
            assert mode is GenerationMode.NEGATIVE, f"{operation.label}: no valid request"
