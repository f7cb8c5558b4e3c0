"""Service settings, read from the environment and an optional ``.env`` file."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

#: Default SQLite database file, relative to the working directory.
DEFAULT_DB_FILE = Path("data") / "bridgesafe.db"
#: Open interval allowed for ``CHARACTERISTIC_QUANTILE``.
CHARACTERISTIC_QUANTILE_RANGE = (0.5, 0.9999)


class Settings(BaseSettings):
    """Runtime configuration of the service.

    Every field maps to an upper-case environment variable of the same name
    (``DATABASE_URL``, ``MODELS_DIR``, ``ADMIN_API_KEY``, ...).
    """

    model_config = SettingsConfigDict(env_file=".env", extra="ignore")

    database_url: str = Field(
        default=f"sqlite:///{DEFAULT_DB_FILE}",
        description="Any SQLAlchemy URL; SQLite files run in WAL mode with synchronous=FULL.",
    )
    models_dir: Path = Field(
        default=Path("models"),
        description="Root of the shipped models/<bridge>/<version>/; only read.",
    )
    retrained_models_dir: Path = Field(
        default=Path("data") / "models",
        description="Writable root where retrains write <bridge>/<version>/ (and their "
        "campaigns); scanned at start-up beside MODELS_DIR.",
    )
    passage_retention_days: int | None = Field(
        default=None, ge=1,
        description="Days a passage stays in the database after it passed; older ones are "
        "moved to ARCHIVE_DIR by python -m app.cli archive. Unset = kept for ever.",
    )
    archive_dir: Path = Field(
        default=Path("data") / "archive",
        description="Writable root of the passage archive: <bridge>/<YYYY-MM>/part-<first "
        "seq>-<last seq>.parquet, written by python -m app.cli archive.",
    )
    admin_api_key: SecretStr | None = Field(
        default=None,
        description="Bootstrap admin key (every scope) for X-API-Key, not stored; unset, empty "
        "or blank = none (admin routes then need a stored admin key, or answer 503).",
    )
    require_api_keys: bool = Field(
        default=False,
        description="true: every route but /health/*, /docs, /redoc and /openapi.json needs a "
        "key with its scope; false: ingest and read routes are open (loopback or a trusted "
        "network only).",
    )
    max_batch_size: int = Field(default=1000, ge=1, le=100_000)
    max_exceedance_samples: int = Field(default=2_000_000, ge=1000, le=50_000_000)
    default_exceedance_samples: int = Field(default=1_000_000, ge=1000)
    max_body_bytes: int = Field(default=2_000_000, ge=1024, description="Request body cap, bytes.")
    max_concurrent_exceedance: int = Field(default=2, ge=1, le=16)
    exceedance_chunk_rows: int = Field(default=16_384, ge=1000, description="ONNX rows per run.")
    onnx_threads: int = Field(default=1, ge=1, le=64, description="onnxruntime intra-op threads.")
    group_commit_max_rows: int = Field(default=2000, ge=1)
    warning_utilisation: float = Field(
        default=0.8, gt=0.0, le=1.0, description="Utilisation from which the verdict is 'warning'."
    )
    characteristic_quantile: float = Field(
        default=0.95,
        description="Quantile q of one passage's response used for the verdict: characteristic "
        "value = exp(mu + Phi^-1(q) sigma) of the model's lognormal; in (0.5, 0.9999).",
    )
    anomaly_z: float = Field(
        default=4.0, ge=2.0, le=20.0,
        description="A measured response with |z| above it is listed in the passage's "
        "anomalies (docs/monitoring.md).",
    )
    drift_reference: float = Field(
        default=1.0, ge=0.0, le=5.0, description="CUSUM reference k, in units of z."
    )
    drift_threshold: float = Field(
        default=6.0, gt=0.0, le=100.0, description="CUSUM alarm threshold h, in units of z."
    )
    retrain_target: str = Field(
        default="simcore.retrain:retrain",
        description="'module:function' run in the retrain worker process (signature of "
        "simcore.retrain.retrain).",
    )
    retrain_dask_scheduler: str | None = Field(
        default=None,
        pattern=r"^(tcp|tls|ucx|inproc)://\S+$",
        description="Dask scheduler address (e.g. tcp://host:8786): a retrain's Monte-Carlo "
        "campaigns run on that cluster; unset = local processes of the worker.",
    )
    register_default_bridge: bool = True
    revision_poll_s: float = Field(
        default=0.5, gt=0.0, le=2.0,
        description="Seconds between two reads of the service revision: a change made "
        "through another worker process is served here within about this time.",
    )
    limit_concurrency: int = Field(
        default=1000, ge=1, le=100_000,
        description="Most connections plus in-flight requests one uvicorn worker holds; "
        "beyond it new requests get 503.",
    )
    request_header_timeout_s: float = Field(
        default=10.0, gt=0.0, le=600.0,
        description="Seconds a connection may take to send a request's headers, counted from "
        "the connection (first request) or the request's first byte; then it is closed.",
    )
    keep_alive_timeout_s: float = Field(
        default=5.0, gt=0.0, le=600.0,
        description="Seconds an idle keep-alive connection stays open after a response.",
    )

    @field_validator("admin_api_key")
    @classmethod
    def _blank_key_is_unset(cls, value: SecretStr | None) -> SecretStr | None:
        """A key of only whitespace would never match a sent header: treat it as unset."""
        if value is not None and not value.get_secret_value().strip():
            return None
        return value

    @field_validator("characteristic_quantile")
    @classmethod
    def _quantile_range(cls, value: float) -> float:
        low, high = CHARACTERISTIC_QUANTILE_RANGE
        if not low < value < high:
            raise ValueError(
                f"CHARACTERISTIC_QUANTILE must lie strictly between {low} and {high} "
                f"(a one-sided quantile above the median), got {value}"
            )
        return value


@lru_cache
def get_settings() -> Settings:
    """Return the process-wide settings (read once)."""
    return Settings()
