"""softarm: Cosserat-rod dynamics, certified controllers and lab hardware for soft arms.

The compiled core (``softarm._core``) is imported lazily by the modules that need it, so the
pure-Python parts (beam synthesis, identification, hardware drivers) work on their own.
"""

__version__ = "0.1.0"


def __getattr__(name):
    # softarm.run (the one loop, softarm.plant) without importing the core at package import.
    if name == "run":
        from softarm.plant import run

        return run
    raise AttributeError(f"module 'softarm' has no attribute {name!r}")
