"""The dissertation's physical arms: geometry, actuators and their mappings (Sections 3.2, 3.3)."""
