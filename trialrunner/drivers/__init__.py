"""Drivers for real sensors: Touch Board (serial), ATI Net CAN OEM (CAN), ATI RDT (UDP).

Each driver implements a role of ``trialrunner.devices.base`` and is registered by
name in ``trialrunner.devices.registry``. The byte-level codecs live in the
``*_wire`` modules, pure and separately testable; the emulators reuse them.
"""
