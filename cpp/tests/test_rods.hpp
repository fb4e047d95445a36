// Rod descriptions shared by the C++ tests.
#pragma once
#include "softarm/rod_model.hpp"

// Heap allocations counted since the start of the test binary (test_core.cpp).
long allocations_so_far();

// The steel benchmark of shared/DESIGN.md 3.1: E 200 GPa, Poisson 0.3, rho 8000 kg/m^3.
inline softarm::RodSpec steel_rod(int N, double r = 1e-3, double L = 0.5) {
  softarm::RodSpec s;
  s.length = L;
  s.n_intervals = N;
  s.dim_a.assign(N + 1, r);
  s.E = 200e9;
  s.G = 200e9 / (2 * 1.3);
  s.rho = 8000;
  return s;
}
