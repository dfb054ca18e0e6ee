# SMA Lab in a container: `docker-compose up` serves the simulated rig; with a serial
# board on the host, `SMALAB_BOARD_DEVICE=/dev/ttyACM0 docker-compose --profile board up board`
# (one of the two at a time: both publish the same ports).
#
# The loop's real-time set-up (docs/realtime.md): it asks for SCHED_FIFO (priority 10) and
# locks its memory (mlockall); without them it runs, at normal priority, and /api/health
# says so (loop.realtime: sched_fifo, mlock). cap_add SYS_NICE gives SCHED_FIFO; the
# ulimits let a non-root user have it too (rtprio) and lock any amount of memory (memlock).
x-backend: &backend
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
  cap_add:
    - SYS_NICE
  ulimits:
    rtprio: 10      # the loop's SCHED_FIFO priority (smalab.backend.loop.process.FIFO_PRIORITY)
    memlock: -1     # unlimited: mlockall of the whole loop process

services:
  backend:
    <<: *backend
  # The serial board (docs/hardware.md): the host's port passed in as /dev/ttyACM0. Only
  # with `--profile board`; the port is opened exclusively (a second server on it is refused).
  board:
    <<: *backend
    profiles: ["board"]
    devices:
      - "${SMALAB_BOARD_DEVICE:-/dev/ttyACM0}:/dev/ttyACM0"
    environment:
      SMALAB_AUTH_TOKEN: ${SMALAB_AUTH_TOKEN:?set SMALAB_AUTH_TOKEN (16+ characters) for a server beyond loopback}
    command: ["smalab", "serve", "--rig", "serial", "--device", "/dev/ttyACM0"]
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
