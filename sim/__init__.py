"""The simulated SMA rig's physics: pure, deterministic functions of state and input.

Nothing here reads a clock or does I/O; time is passed in. `sim` imports nothing
else of SMA Lab's, so both the simulated driver and the controller can use it.
"""
