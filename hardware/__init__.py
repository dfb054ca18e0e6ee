"""Drivers for the rig behind one small interface (`driver.Driver`); the loop process
opens the one the rig file's `driver` names: the simulated rig (`sim_driver`), the serial
DAQ board (`serial_driver`; its settings in `serial_config`, its port in `serial_port`, its
latches read by `serial_faults`, its wire format in `protocol`, a board emulator for tests in
`emulator`, its C++ firmware in `firmware/`) and the Sensoray 626 card (`s626_driver`;
its wiring in `s626_config`, its counters in `s626_counters`, comedi's bindings found by
`comedi_bindings`).
Nothing here imports the backend; only the sim driver and the emulator import the
simulated rig (import-linter checks both)."""
