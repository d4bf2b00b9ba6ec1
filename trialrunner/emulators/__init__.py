"""Byte-level emulators of the lab's sensors, for tests, demos and bench bring-up.

Each speaks exactly the device's wire format (the codecs in ``trialrunner.drivers.
*_wire``) over the real transport — a pty or TCP socket, a python-can bus, UDP on
127.0.0.1 — so the real driver and parser are always on the path. Each is driven by
a value source (a callable of time) and injects faults on demand.
"""
