# SMA Lab: the backend (loop, API, storage, 3D view) and the panel, on the
# simulated rig. No Docker engine runs on the development machines: tests
# validate docker-compose.yml with `docker-compose config` and this file's
# paths (tests/compose/); nobody builds it there.
FROM node:22-slim AS panel
WORKDIR /panel
COPY frontend/package.json frontend/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY frontend/ ./
RUN npm run build

FROM python:3.11-slim
WORKDIR /app
# The pinned, hash-checked dependencies first (requirements/lock-runtime.txt, made by
# scripts/lock from pyproject.toml: the same pins as the development lock).
COPY requirements/lock-runtime.txt requirements/
RUN pip install --no-cache-dir --require-hashes -r requirements/lock-runtime.txt
COPY pyproject.toml setup.py MANIFEST.in README.md LICENSE ./
COPY backend backend
COPY sim sim
COPY hardware hardware
COPY smalab_root smalab_root
COPY examples examples
COPY rigs rigs
# The panel built in the Node stage: setup.py puts it into the package (smalab/panel),
# which the server serves.
COPY --from=panel /panel/dist frontend/dist
RUN pip install --no-cache-dir --no-deps . && pip check
ENV SMALAB_STORAGE_DIR=/data \
    SMALAB_HOST=0.0.0.0
VOLUME ["/data"]
EXPOSE 8000
# Bound beyond loopback, the server refuses to start without SMALAB_AUTH_TOKEN.
CMD ["smalab", "serve"]
