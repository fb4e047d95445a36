"""Import of the compiled core with an actionable message when it is missing or cannot run here."""

from __future__ import annotations


def _missing_cpu_flags() -> list[str]:
    """CPU features the module was compiled for (``_build_info``) that this CPU lacks."""
    try:
        from softarm._build_info import REQUIRED_CPU_FLAGS
    except ImportError:  # a development build without the file: nothing to check
        return []
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            flags = next((line.split(":", 1)[1].split() for line in f
                          if line.startswith("flags")), None)
    except OSError:
        return []
    return [] if flags is None else [x for x in REQUIRED_CPU_FLAGS if x not in flags]


_missing = _missing_cpu_flags()
if _missing:
    raise ImportError(
        f"softarm's C++ core was built for CPU features {', '.join(_missing)} that this CPU does "
        "not have; rebuild it here with 'pip install . -Ccmake.define.SOFTARM_AVX2=OFF' "
        "(portable, somewhat slower)")

try:
    from softarm import _core as core
except ImportError as exc:  # pragma: no cover - only without a built extension
    raise ImportError(
        "softarm's C++ core (softarm._core) is not built; install the package with "
        "'pip install .' or run './dev setup'") from exc

ConvergenceError = core.ConvergenceError

__all__ = ["ConvergenceError", "core"]
