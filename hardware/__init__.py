"""Drivers for the rig: one small interface (`driver.Driver`), the simulated
driver (`sim_driver`), and later the real DAQs; chosen by one setting."""
