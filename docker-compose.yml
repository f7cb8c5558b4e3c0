# bridgesafe: `docker compose up --build` (SQLite in the `data` volume), or with PostgreSQL:
#   POSTGRES_PASSWORD=... DATABASE_URL=postgresql+psycopg://bridgesafe:...@postgres:5432/bridgesafe \
#   docker compose --profile postgres up --build
services:
  bridgesafe:
    build: .
    image: bridgesafe:0.1.0
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      DATABASE_URL: ${DATABASE_URL:-sqlite:////srv/bridgesafe/data/bridgesafe.db}
      # Shipped models, inside the image (read-only): never a volume, so a newer image's models
      # are served. Retrained versions persist in the data volume.
      MODELS_DIR: /srv/bridgesafe/models
      RETRAINED_MODELS_DIR: /srv/bridgesafe/data/models
      # Bootstrap admin key; unset or empty: admin routes answer 503 until a stored admin key
      # exists. The port is published on the host's loopback only: with REQUIRE_API_KEYS=false
      # the ingest and read routes are open to that host.
      ADMIN_API_KEY: ${ADMIN_API_KEY:-}
      REQUIRE_API_KEYS: ${REQUIRE_API_KEYS:-false}
    volumes:
      - data:/srv/bridgesafe/data
    restart: unless-stopped
    stop_grace_period: 30s

  postgres:
    profiles: ["postgres"]
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: bridgesafe
      POSTGRES_DB: bridgesafe
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-}  # required by the image; set it in the environment
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U bridgesafe -d bridgesafe"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

volumes:
  data:
  pgdata:
