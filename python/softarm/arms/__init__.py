"""The dissertation's physical arms built from rods, actuators and sensors (one module per arm)."""
