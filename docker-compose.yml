services:
  backend:
    build: .
    image: smalab-backend
    ports:
      - "8000:8000"   # the API, the panel and the 3D view (/view/; viser itself listens on loopback only)
    environment:
      SMALAB_AUTH_TOKEN: ${SMALAB_AUTH_TOKEN:?set SMALAB_AUTH_TOKEN (16+ characters) for a server beyond loopback}
      SMALAB_SIM_SPEED: ${SMALAB_SIM_SPEED:-1}
    volumes:
      - smalab-data:/data
    restart: unless-stopped
  # Optional, `docker-compose --profile dask up`: a Dask cluster for
  # `smalab tune|sweep --scheduler tcp://HOST:8786` (docs/tuning.md); the workers
  # run the batch simulator from the same image.
  dask-scheduler:
    image: smalab-backend
    profiles: ["dask"]
    command: ["dask", "scheduler", "--port", "8786", "--dashboard-address", ":8787"]
    ports:
      - "8786:8786"   # the scheduler
      - "8787:8787"   # its dashboard
  dask-worker:
    image: smalab-backend
    profiles: ["dask"]
    command: ["dask", "worker", "tcp://dask-scheduler:8786", "--nthreads", "1"]
    depends_on:
      - dask-scheduler
    deploy:
      replicas: 2
volumes:
  smalab-data:
