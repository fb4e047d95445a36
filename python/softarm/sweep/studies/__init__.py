"""Studies shipped with :mod:`softarm.sweep` (each registered in :mod:`softarm.sweep.registry`)."""
