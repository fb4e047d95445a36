// Bindings of the per-node controller terms; filled in by the tracking-controller work.
#include <nanobind/nanobind.h>

namespace nb = nanobind;

void bind_controller(nb::module_&) {}
