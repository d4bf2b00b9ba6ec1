"""Device roles (robot, capacitive sensor, force/torque sensor) and their backends."""
