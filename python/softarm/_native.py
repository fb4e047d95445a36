"""Import of the compiled core with an actionable message when it is missing."""

try:
    from softarm import _core as core
except ImportError as exc:  # pragma: no cover - only without a built extension
    raise ImportError(
        "softarm's C++ core (softarm._core) is not built; install the package with "
        "'pip install .' or run './dev setup'") from exc

ConvergenceError = core.ConvergenceError

__all__ = ["ConvergenceError", "core"]
