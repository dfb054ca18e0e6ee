# SMA Lab backend on the simulated rig. (No Docker engine runs on the
# development machines; tests validate docker-compose.yml, they do not build.)
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend backend
COPY sim sim
COPY hardware hardware
COPY examples examples
RUN pip install --no-cache-dir .
ENV SMALAB_STORAGE_DIR=/data
VOLUME ["/data"]
CMD ["smalab", "simulate", "examples/steps_paper.json"]
