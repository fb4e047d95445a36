#include "softarm/actuators.hpp"

#include <cmath>
#include <string>

#include "softarm/rod_model.hpp"

namespace softarm {

void ActuatorLoads::resize(int n_intervals) {
  n_intervals_ = n_intervals;
  n_local.assign(4 * n_intervals + 1, Vec3::Zero());
  m_local.assign(4 * n_intervals + 1, Vec3::Zero());
  acts_.clear();
  active = false;
}

int ActuatorLoads::add(const RodModel& model, double s0, double s1,
                       const std::vector<Eigen::Vector2d>& offsets) {
  const double L = model.spec().length;
  const int N = model.N();
  if (N != n_intervals_) throw InvalidArgument("actuators: workspace sized for another rod");
  if (!(std::isfinite(s0) && std::isfinite(s1) && 0.0 <= s0 && s0 < s1 && s1 <= L * (1 + 1e-12)))
    throw InvalidArgument("actuator span (s0, s1) must satisfy 0 <= s0 < s1 <= L [m]");
  auto node_of = [&](double s, const char* which) {
    const long j = std::lround(s / L * N);
    if (std::abs(j * L / N - s) > 1e-9 * L)
      throw InvalidArgument(std::string("actuator span ") + which + " = " + std::to_string(s) +
                            " m is not a node (s = j L / N); choose N so that it is");
    return static_cast<int>(j);
  };
  const int j0 = node_of(s0, "s0"), j1 = node_of(s1, "s1");
  if (offsets.empty()) throw InvalidArgument("actuator offsets must have at least one element");
  for (const auto& r : offsets)
    if (!r.allFinite()) throw InvalidArgument("actuator offsets must be finite [m]");
  acts_.push_back(Span{4 * j0, 4 * j1, j1 == N, offsets});
  return static_cast<int>(acts_.size()) - 1;
}

void ActuatorLoads::set_tensions(int index, const double* T, int k) {
  if (index < 0 || index >= size()) throw InvalidArgument("actuator index out of range");
  Span& a = acts_[index];
  if (k != static_cast<int>(a.offsets.size()))
    throw InvalidArgument("actuator tensions must have one entry per element (k = " +
                          std::to_string(a.offsets.size()) + ")");
  Vec3 f = Vec3::Zero(), m = Vec3::Zero();
  for (int i = 0; i < k; ++i) {
    if (!std::isfinite(T[i])) throw InvalidArgument("actuator tensions must be finite [N]");
    // Element force T e3 at r = (x, y, 0): moment r x (T e3) = T (y, -x, 0).
    f.z() += T[i];
    m.x() += T[i] * a.offsets[i].y();
    m.y() -= T[i] * a.offsets[i].x();
  }
  a.force = f;
  a.moment = m;
  refresh();
}

void ActuatorLoads::resultant(int index, Vec3& force, Vec3& moment) const {
  const Span& a = acts_.at(index);
  force = a.force;
  moment = a.moment;
}

void ActuatorLoads::refresh() {
  for (auto& v : n_local) v.setZero();
  for (auto& v : m_local) v.setZero();
  active = false;
  const int tip = static_cast<int>(n_local.size()) - 1;
  for (const Span& a : acts_) {
    if (a.force.isZero(0.0) && a.moment.isZero(0.0)) continue;
    active = true;
    for (int s = a.slot_begin; s < a.slot_end; ++s) {
      n_local[s] += a.force;
      m_local[s] += a.moment;
    }
    if (a.at_tip) {
      n_local[tip] += a.force;
      m_local[tip] += a.moment;
    }
  }
}

}  // namespace softarm
