"""Drivers for the rig behind one small interface (`driver.Driver`), chosen by the
rig setting: the simulated rig (`sim_driver`), the serial DAQ board (`serial_driver`,
its wire format in `protocol`, and a board emulator in `emulator` for tests), and
the Sensoray 626 card (`s626_driver`)."""
