"""Drivers for the rig: the interface, the simulated driver and real DAQs.

The `Driver` interface and the drivers arrive with the instrument (issue 3);
the foundation runs the simulated rig (`sim.rig.SimRig`) directly, headless.
"""
