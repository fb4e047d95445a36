// Per-node controller terms (issue: decentralized inverse-dynamics tracking) are added here.
#include "softarm/stepper.hpp"
