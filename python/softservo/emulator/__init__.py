"""Hardware emulators: the simulated robot behind Dynamixel servos and a marker stream."""
