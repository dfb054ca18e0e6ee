# SMA Lab: the backend (loop, API, storage) on the simulated rig.
# No Docker engine runs on the development machines: tests validate
# docker-compose.yml with `docker-compose config`; nobody builds this there.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend backend
COPY sim sim
COPY hardware hardware
COPY examples examples
RUN pip install --no-cache-dir .
ENV SMALAB_STORAGE_DIR=/data \
    SMALAB_HOST=0.0.0.0
VOLUME ["/data"]
EXPOSE 8000 8080
# Bound beyond loopback, the server refuses to start without SMALAB_AUTH_TOKEN.
CMD ["smalab", "serve"]
