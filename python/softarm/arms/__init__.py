"""The dissertation's physical arms (Sections 3.2, 3.3): rods, actuators, sensors and their
mappings, one module per concept."""
