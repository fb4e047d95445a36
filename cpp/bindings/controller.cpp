// Bindings of the decentralized inverse-dynamics tracking controller (controller.hpp).
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <string>

#include "arrays.hpp"
#include "softarm/controller.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace softarm;
using namespace softarm::bindings;

namespace {

void load_vals(const char* name, const Vec1& a, std::vector<double>& dst, bool nonneg) {
  if (a.shape(0) != dst.size())
    throw InvalidArgument(std::string(name) + " must have N+1 = " + std::to_string(dst.size()) + " entries, got " +
                          std::to_string(a.shape(0)));
  for (size_t i = 0; i < dst.size(); ++i) {
    const double x = a.data()[i];
    if (!std::isfinite(x) || (nonneg && x < 0))
      throw InvalidArgument(std::string(name) + " must be finite" + (nonneg ? " and >= 0" : "") +
                            " (node " + std::to_string(i) + ")");
  }
  dst.assign(a.data(), a.data() + a.shape(0));
}

TrackingLaw parse_law(const std::string& s) {
  if (s == "inverse_dynamics") return TrackingLaw::InverseDynamics;
  if (s == "literal") return TrackingLaw::Literal;
  throw InvalidArgument("law must be 'inverse_dynamics' or 'literal', got '" + s + "'");
}

Feedforward parse_ff(const std::string& s) {
  if (s == "bdf") return Feedforward::Bdf;
  if (s == "analytic") return Feedforward::Analytic;
  throw InvalidArgument("feedforward must be 'bdf' or 'analytic', got '" + s + "'");
}

}  // namespace

void bind_controller(nb::module_& m) {
  nb::class_<TrackingController>(m, "TrackingController",
                                 "Per-node inverse-dynamics tracking term (3.10)-(3.19); registers itself "
                                 "with the simulator, which keeps it alive.")
      .def("__init__", [](TrackingController* self, Simulator& sim, const std::string& law,
                          const std::string& ff) {
        new (self) TrackingController(sim, parse_law(law), parse_ff(ff));
      }, "sim"_a, "law"_a = "inverse_dynamics", "feedforward"_a = "bdf", nb::keep_alive<2, 1>())
      .def("set_reference", [](TrackingController& c, Rows3 v, Rows3 u, Rows3 v_t, Rows3 v_tt, Rows3 u_t,
                               Rows3 u_tt) {
        TrackingReference& r = c.reference();
        copy_rows("v_ref", v, r.v);
        copy_rows("u_ref", u, r.u);
        copy_rows("v_ref_t", v_t, r.v_t);
        copy_rows("v_ref_tt", v_tt, r.v_tt);
        copy_rows("u_ref_t", u_t, r.u_t);
        copy_rows("u_ref_tt", u_tt, r.u_tt);
      }, "v"_a, "u"_a, "v_t"_a, "v_tt"_a, "u_t"_a, "u_tt"_a,
         "Reference strains at the nodes for the next step, each (N+1, 3), local frame.")
      .def("prepare_static", &TrackingController::prepare_static,
           "Targets for a static solve at the current reference (call before solve_static).")
      .def_prop_rw("law", [](const TrackingController& c) {
        return std::string(c.law == TrackingLaw::Literal ? "literal" : "inverse_dynamics");
      }, [](TrackingController& c, const std::string& s) { c.law = parse_law(s); })
      .def_prop_rw("feedforward", [](const TrackingController& c) {
        return std::string(c.feedforward == Feedforward::Bdf ? "bdf" : "analytic");
      }, [](TrackingController& c, const std::string& s) { c.feedforward = parse_ff(s); })
      .def_prop_rw("v1", [](const TrackingController& c) { return scalars(c.v1); },
                   [](TrackingController& c, Vec1 a) { load_vals("v1", a, c.v1, true); }, nb::rv_policy::move)
      .def_prop_rw("p1", [](const TrackingController& c) { return scalars(c.p1); },
                   [](TrackingController& c, Vec1 a) { load_vals("p1", a, c.p1, true); }, nb::rv_policy::move)
      .def_prop_rw("v2", [](const TrackingController& c) { return scalars(c.v2); },
                   [](TrackingController& c, Vec1 a) { load_vals("v2", a, c.v2, true); }, nb::rv_policy::move)
      .def_prop_rw("p2", [](const TrackingController& c) { return scalars(c.p2); },
                   [](TrackingController& c, Vec1 a) { load_vals("p2", a, c.p2, true); }, nb::rv_policy::move)
      .def_prop_rw("active", [](const TrackingController& c) { return scalars(c.active); },
                   [](TrackingController& c, Vec1 a) { load_vals("active", a, c.active, true); },
                   nb::rv_policy::move)
      .def_prop_ro("f_a", [](const TrackingController& c) { return vec_rows(c.f_a); }, nb::rv_policy::move)
      .def_prop_ro("l_a", [](const TrackingController& c) { return vec_rows(c.l_a); }, nb::rv_policy::move)
      .def_prop_ro("v_cmd", [](const TrackingController& c) { return vec_rows(c.v_cmd); }, nb::rv_policy::move)
      .def_prop_ro("u_cmd", [](const TrackingController& c) { return vec_rows(c.u_cmd); }, nb::rv_policy::move)
      .def_prop_ro("tip_force", [](const TrackingController& c) { return c.tip_force; })
      .def_prop_ro("tip_moment", [](const TrackingController& c) { return c.tip_moment; })
      .def("closed_loop_gains", [](const TrackingController& c, int j) {
        if (j < 0 || j >= static_cast<int>(c.v1.size())) throw nb::index_error("node index out of range");
        Eigen::Matrix<double, 6, 1> kv, kp;
        c.closed_loop_gains(j, kv.data(), kp.data());
        return nb::make_tuple(kv, kp);
      }, "j"_a, "(K'_v, K'_p) diagonals of (3.19) at node j: (v_x, v_y, v_z, u_x, u_y, u_z).")
      .def("gains", [](const TrackingController& c, int k) {
        if (k < 0 || k >= 2 * static_cast<int>(c.v1.size()) - 1) throw nb::index_error("point index out of range");
        Vec3 km1, kv1, kp1, km2, kv2, kp2;
        c.gains_at(k, km1, kv1, kp1, km2, kv2, kp2);
        nb::dict d;
        d["K_m1"] = km1;
        d["K_v1"] = kv1;
        d["K_p1"] = kp1;
        d["K_m2"] = km2;
        d["K_v2"] = kv2;
        d["K_p2"] = kp2;
        return d;
      }, "k"_a, "Gain diagonals (3.11) at evaluation point k (2j node j, 2j+1 midpoint).");
}
