"""The control loop: its own OS process, owning the driver, paced against
absolute deadlines; commands in through a pipe, telemetry out through a
shared-memory ring that never blocks it."""
