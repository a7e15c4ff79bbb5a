//! shearcell-daq: device model, rig protocol, rig backends, protocol executor, safety interlocks,
//! recorder and log format. Not yet built: see the recorded-runs and serial-rig issues.
