"""Controller synthesis (H-infinity LMI designs, observers)."""
