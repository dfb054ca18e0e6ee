# SMA Lab: the backend (loop, API, storage, 3D view) and the panel, on the
# simulated rig. No Docker engine runs on the development machines: tests
# validate docker-compose.yml with `docker-compose config`; nobody builds it there.
FROM node:22-slim AS panel
WORKDIR /panel
COPY frontend/package.json frontend/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY frontend/ ./
RUN npm run build

FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend backend
COPY sim sim
COPY hardware hardware
COPY smalab_root smalab_root
COPY examples examples
RUN pip install --no-cache-dir .
COPY --from=panel /panel/dist /app/panel
ENV SMALAB_STORAGE_DIR=/data \
    SMALAB_HOST=0.0.0.0 \
    SMALAB_PANEL_DIR=/app/panel
VOLUME ["/data"]
EXPOSE 8000
# Bound beyond loopback, the server refuses to start without SMALAB_AUTH_TOKEN.
CMD ["smalab", "serve"]
