# One image for the API and the workers; the frontend is built in a first stage.
FROM node:20-bookworm-slim AS frontend
WORKDIR /src/frontend
COPY frontend/package.json frontend/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY frontend/ ./
# The OpenAPI schema and generated client are committed, so no Python is needed here.
RUN npx vite build

FROM python:3.11-slim-bookworm
WORKDIR /app
COPY pyproject.toml alembic.ini ./
COPY backend/ backend/
COPY workers/ workers/
COPY migrations/ migrations/
RUN pip install --no-cache-dir -e .
COPY --from=frontend /src/frontend/dist frontend/dist
RUN useradd --create-home gausslab && mkdir -p var && chown gausslab var
USER gausslab
EXPOSE 8000
CMD ["gausslab", "serve", "--host", "0.0.0.0", "--port", "8000"]
