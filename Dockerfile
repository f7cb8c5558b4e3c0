# bridgesafe service image: FastAPI + uvicorn, SQLite (or PostgreSQL) and the shipped models.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /srv/bridgesafe

RUN groupadd --system --gid 10001 bridgesafe \
    && useradd --system --uid 10001 --gid bridgesafe --home-dir /srv/bridgesafe bridgesafe

# The pinned, hash-checked dependencies first (a cached layer), then the project itself with
# nothing resolved. simcore is installed too: the admin retrain job runs its campaign in a
# worker process.
COPY requirements.lock ./
RUN pip install --no-deps -r requirements.lock
COPY pyproject.toml README.md ./
COPY app ./app
COPY simcore ./simcore
RUN pip install --no-deps . && pip check

# The shipped surrogates stay in the image at models/, read-only (owned by root), so a newer
# image brings its own; retrains write to RETRAINED_MODELS_DIR inside the data volume.
COPY models ./models
RUN mkdir -p data/models && chown -R bridgesafe:bridgesafe data

USER bridgesafe

ENV DATABASE_URL=sqlite:////srv/bridgesafe/data/bridgesafe.db \
    MODELS_DIR=/srv/bridgesafe/models \
    RETRAINED_MODELS_DIR=/srv/bridgesafe/data/models

EXPOSE 8000
VOLUME ["/srv/bridgesafe/data"]

HEALTHCHECK --interval=30s --timeout=3s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/health/live', timeout=2).status == 200 else 1)"]

# Migrates the database, registers the default bridge, MODELS_DIR and RETRAINED_MODELS_DIR,
# then runs uvicorn.
CMD ["python", "-m", "app.cli", "serve", "--host", "0.0.0.0", "--port", "8000"]
