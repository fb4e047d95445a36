// Thin nanobind layer: numpy in and out, the GIL released while the core steps.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <string>

#include "softarm/multiple_shooting.hpp"
#include "softarm/stepper.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace softarm;

void bind_controller(nb::module_& m);  // cpp/bindings/controller.cpp

namespace {

using Rows3 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Vec1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

template <int C>
nb::ndarray<nb::numpy, double> new_array(size_t rows, std::initializer_list<size_t> shape, double** out) {
  size_t n = rows * C;
  double* buf = new double[n];
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  *out = buf;
  return nb::ndarray<nb::numpy, double>(buf, shape.size(), shape.begin(), owner);
}

nb::ndarray<nb::numpy, double> vec_rows(const std::vector<Vec3>& a) {
  double* buf;
  auto arr = new_array<3>(a.size(), {a.size(), 3}, &buf);
  for (size_t i = 0; i < a.size(); ++i)
    for (int c = 0; c < 3; ++c) buf[3 * i + c] = a[i][c];
  return arr;
}

nb::ndarray<nb::numpy, double> mat_rows(const std::vector<Mat3>& a) {
  double* buf;
  auto arr = new_array<9>(a.size(), {a.size(), 3, 3}, &buf);
  for (size_t i = 0; i < a.size(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) buf[9 * i + 3 * r + c] = a[i](r, c);
  return arr;
}

std::vector<Vec3> to_vec_rows(const char* name, const Rows3& a, size_t rows) {
  if (a.shape(0) != rows || a.shape(1) != 3)
    throw InvalidArgument(std::string(name) + " must have shape (" + std::to_string(rows) +
                          ", 3), got (" + std::to_string(a.shape(0)) + ", " +
                          std::to_string(a.shape(1)) + ")");
  std::vector<Vec3> out(rows);
  const double* d = a.data();
  for (size_t i = 0; i < rows; ++i) {
    out[i] = Vec3(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    if (!out[i].allFinite()) throw InvalidArgument(std::string(name) + " contains NaN or inf");
  }
  return out;
}

void copy_rows(const char* name, const Rows3& a, std::vector<Vec3>& dst) {
  if (a.shape(0) != dst.size() || a.shape(1) != 3)
    throw InvalidArgument(std::string(name) + " must have shape (N+1, 3) = (" +
                          std::to_string(dst.size()) + ", 3)");
  const double* d = a.data();
  for (size_t i = 0; i < dst.size(); ++i) {
    Vec3 v(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    if (!v.allFinite()) throw InvalidArgument(std::string(name) + " contains NaN or inf");
    dst[i] = v;
  }
}

Vec3 finite3(const char* name, const Vec3& v) {
  if (!v.allFinite()) throw InvalidArgument(std::string(name) + " must be finite");
  return v;
}

RodModel make_model(double length, int N, const std::string& shape, Vec1 dim_a, Vec1 dim_b, double E,
                    double G, double rho, double tau, nb::object b_se, nb::object b_bt,
                    nb::object v_star, nb::object u_star, const Vec3& p0, const Mat3& R0) {
  RodSpec s;
  s.length = length;
  s.n_intervals = N;
  if (shape == "circular") s.shape = SectionShape::Circular;
  else if (shape == "rectangular") s.shape = SectionShape::Rectangular;
  else throw InvalidArgument("shape must be 'circular' or 'rectangular', got '" + shape + "'");
  s.dim_a.assign(dim_a.data(), dim_a.data() + dim_a.shape(0));
  s.dim_b.assign(dim_b.data(), dim_b.data() + dim_b.shape(0));
  s.E = E;
  s.G = G;
  s.rho = rho;
  s.tau = tau;
  if (N < 2) throw InvalidArgument("N (number of intervals, ds = L/N) must be >= 2");
  const size_t nn = static_cast<size_t>(N) + 1;
  if (!b_se.is_none()) s.b_se = to_vec_rows("b_se", nb::cast<Rows3>(b_se), nn);
  if (!b_bt.is_none()) s.b_bt = to_vec_rows("b_bt", nb::cast<Rows3>(b_bt), nn);
  if (!v_star.is_none()) s.v_star = to_vec_rows("v_star", nb::cast<Rows3>(v_star), nn);
  if (!u_star.is_none()) s.u_star = to_vec_rows("u_star", nb::cast<Rows3>(u_star), nn);
  s.p0 = p0;
  s.R0 = R0;
  return RodModel(s);
}

nb::ndarray<nb::numpy, double> node_rates(const Simulator& s, bool curvature) {
  std::vector<Vec3> a(s.model().n_nodes());
  for (size_t j = 0; j < a.size(); ++j) {
    const int jj = static_cast<int>(j);
    a[j] = curvature ? s.u_t(jj) : s.v_t(jj);
  }
  return vec_rows(a);
}

nb::dict report_dict(const SolveReport& r) {
  nb::dict d;
  d["converged"] = r.converged;
  d["iterations"] = r.iterations;
  d["residual_evals"] = r.residual_evals;
  d["lane_passes"] = r.lane_passes;
  d["residual"] = r.residual;
  d["flag"] = r.flag;
  return d;
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "softarm C++ core: Cosserat rod dynamics (Section 3.1.1 of the dissertation)";
  nb::exception<ConvergenceError>(m, "ConvergenceError", PyExc_RuntimeError);
  bind_controller(m);

  nb::class_<RodModel>(m, "RodModel")
      .def_prop_ro("N", &RodModel::N)
      .def_prop_ro("length", [](const RodModel& r) { return r.spec().length; })
      .def_prop_ro("ds", &RodModel::ds)
      .def_prop_ro("alpha_c", &RodModel::alpha_c)
      .def("section", [](const RodModel& r, int k) {
        if (k < 0 || k >= r.n_points()) throw nb::index_error("point index out of range");
        SectionProps s = r.section(k);
        nb::dict d;
        d["area"] = s.area;
        d["inertia"] = s.inertia;
        d["k_se"] = s.k_se;
        d["k_bt"] = s.k_bt;
        d["b_se"] = s.b_se;
        d["b_bt"] = s.b_bt;
        return d;
      }, "k"_a, "Section properties at point k (2j = node j, 2j+1 = midpoint of interval j).");

  m.def("make_model", &make_model, "length"_a, "N"_a, "shape"_a, "dim_a"_a, "dim_b"_a, "E"_a, "G"_a,
        "rho"_a, "tau"_a, "b_se"_a.none(), "b_bt"_a.none(), "v_star"_a.none(), "u_star"_a.none(),
        "p0"_a, "R0"_a, "Build a validated rod model; node arrays have N+1 rows.");

  nb::class_<Simulator>(m, "Simulator")
      .def("__init__", [](Simulator* self, const RodModel& model, double dt, double alpha,
                          const std::string& solver, double tol, int max_iterations, const std::string& jacobian,
                          int refresh_after, int refresh_every, int segments) {
        if (!(std::isfinite(tol) && tol > 0)) throw InvalidArgument("tol must be positive");
        if (max_iterations < 1) throw InvalidArgument("max_iterations must be >= 1");
        if (segments < 0 || segments > model.N())
          throw InvalidArgument("segments must be in [0, N] (0 = automatic)");
        ShootingOptions o;
        o.tol = tol;
        o.max_iterations = max_iterations;
        if (jacobian == "fresh") o.jacobian = ShootingJacobian::FreshEachSolve;
        else if (jacobian == "broyden") o.jacobian = ShootingJacobian::Broyden;
        else throw InvalidArgument("jacobian must be 'fresh' or 'broyden', got '" + jacobian + "'");
        o.refresh_after = refresh_after;
        o.refresh_every = refresh_every;
        MultipleShootingOptions mo;
        mo.tol = tol;
        mo.max_iterations = max_iterations;
        mo.segments = segments;
        std::unique_ptr<BoundarySolver> bs;
        if (solver == "shooting") bs = std::make_unique<ShootingSolver>(o);
        else if (solver == "multiple_shooting") bs = std::make_unique<MultipleShootingSolver>(mo);
        else if (solver == "auto") bs = std::make_unique<AutoSolver>(o, mo);
        else throw InvalidArgument("solver must be 'auto', 'shooting' or 'multiple_shooting', got '" + solver + "'");
        new (self) Simulator(model, dt, alpha, std::move(bs));
      }, "model"_a, "dt"_a, "alpha"_a, "solver"_a = "auto", "tol"_a = ShootingOptions{}.tol,
         "max_iterations"_a = ShootingOptions{}.max_iterations, "jacobian"_a = "fresh",
         "refresh_after"_a = ShootingOptions{}.refresh_after,
         "refresh_every"_a = ShootingOptions{}.refresh_every, "segments"_a = 0)
      .def("step", [](Simulator& s) {
        nb::gil_scoped_release nogil;
        s.step();
      }, "Advance one time step of dt.")
      .def("advance", [](Simulator& s, long n) {
        nb::gil_scoped_release nogil;
        long evals = 0;
        for (long i = 0; i < n; ++i) evals += s.step().residual_evals;
        return evals;
      }, "n_steps"_a, "Advance n steps in C++; returns the number of arc-length integrations.")
      .def("solve_static", [](Simulator& s, int k) {
        nb::gil_scoped_release nogil;
        s.solve_static(k);
      }, "continuation_steps"_a = 1)
      .def("reset", &Simulator::reset, "t"_a = 0.0)
      .def("set_dim_scale", &Simulator::set_dim_scale, "scale"_a)
      .def_prop_ro("time", &Simulator::time)
      .def_prop_ro("dt", &Simulator::dt)
      .def_prop_ro("alpha", &Simulator::alpha)
      .def_prop_ro("force_scale", &Simulator::force_scale)
      .def_prop_ro("moment_scale", &Simulator::moment_scale)
      .def_prop_ro("last_report", [](const Simulator& s) { return report_dict(s.last_report()); })
      .def_prop_ro("kinetic_energy", &Simulator::kinetic_energy)
      .def_prop_ro("elastic_energy", &Simulator::elastic_energy)
      // Loads and environment.
      .def_prop_rw("gravity", [](Simulator& s) { return s.workspace().env.gravity; },
                   [](Simulator& s, const Vec3& g) { s.workspace().env.gravity = finite3("gravity", g); })
      .def_prop_rw("fluid_density", [](Simulator& s) { return s.workspace().env.fluid_density; },
                   [](Simulator& s, double r) {
                     if (!(std::isfinite(r) && r >= 0)) throw InvalidArgument("fluid_density must be >= 0 [kg/m^3]");
                     s.workspace().env.fluid_density = r;
                   })
      .def_prop_rw("drag", [](Simulator& s) { return s.workspace().env.drag; },
                   [](Simulator& s, const Mat3& C) {
                     if (!C.allFinite()) throw InvalidArgument("drag must be finite");
                     s.workspace().env.drag = C;
                   })
      .def_prop_rw("tip_force", [](Simulator& s) { return s.workspace().tip.force; },
                   [](Simulator& s, const Vec3& f) { s.workspace().tip.force = finite3("tip_force", f); })
      .def_prop_rw("tip_moment", [](Simulator& s) { return s.workspace().tip.moment; },
                   [](Simulator& s, const Vec3& f) { s.workspace().tip.moment = finite3("tip_moment", f); })
      .def_prop_rw("tip_mass", [](Simulator& s) { return s.workspace().tip.mass; },
                   [](Simulator& s, double mtip) {
                     if (!(std::isfinite(mtip) && mtip >= 0)) throw InvalidArgument("tip_mass must be >= 0 [kg]");
                     s.workspace().tip.mass = mtip;
                   })
      .def("set_external", [](Simulator& s, Rows3 f, Rows3 l) {
        copy_rows("force", f, s.workspace().f_ext);
        copy_rows("moment", l, s.workspace().l_ext);
      }, "force"_a, "moment"_a, "Distributed loads per node, global frame [N/m], [N m/m], shape (N+1, 3).")
      // Segment-spanning actuators (actuators.hpp).
      .def("add_actuator", [](Simulator& s, double s0, double s1, Rows3 offsets) {
        if (offsets.shape(1) != 2) throw InvalidArgument("actuator offsets must have shape (k, 2) [m]");
        std::vector<Eigen::Vector2d> off(offsets.shape(0));
        for (size_t i = 0; i < off.size(); ++i) off[i] = {offsets(i, 0), offsets(i, 1)};
        return s.workspace().actuators.add(s.model(), s0, s1, off);
      }, "s0"_a, "s1"_a, "offsets"_a,
         "Register an actuator spanning [s0, s1] [m] (nodes) with element offsets (k, 2) [m]; returns its index.")
      .def("set_actuator_tensions", [](Simulator& s, int index, Vec1 tensions) {
        s.workspace().actuators.set_tensions(index, tensions.data(), static_cast<int>(tensions.shape(0)));
      }, "index"_a, "tensions"_a,
         "Signed element forces (k,) [N] of actuator `index` (> 0 pulls, < 0 pushes), held from the next solve on.")
      .def("actuator_resultant", [](Simulator& s, int index) {
        if (index < 0 || index >= s.workspace().actuators.size()) throw nb::index_error("actuator index out of range");
        Vec3 f, mo;
        s.workspace().actuators.resultant(index, f, mo);
        return nb::make_tuple(f, mo);
      }, "index"_a, "The elements' resultant (force [N], moment [N m]) of actuator `index`, local frame.")
      // Node outputs (copies), shape (N+1, 3) or (N+1, 3, 3).
      .def_prop_ro("p", [](Simulator& s) { return vec_rows(s.workspace().cur.p); }, nb::rv_policy::move)
      .def_prop_ro("R", [](Simulator& s) { return mat_rows(s.workspace().cur.R); }, nb::rv_policy::move)
      .def_prop_ro("v", [](Simulator& s) { return vec_rows(s.workspace().cur.v); }, nb::rv_policy::move)
      .def_prop_ro("u", [](Simulator& s) { return vec_rows(s.workspace().cur.u); }, nb::rv_policy::move)
      .def_prop_ro("q", [](Simulator& s) { return vec_rows(s.workspace().cur.q); }, nb::rv_policy::move)
      .def_prop_ro("w", [](Simulator& s) { return vec_rows(s.workspace().cur.w); }, nb::rv_policy::move)
      .def_prop_ro("n", [](Simulator& s) { return vec_rows(s.workspace().cur.n); }, nb::rv_policy::move)
      .def_prop_ro("m", [](Simulator& s) { return vec_rows(s.workspace().cur.m); }, nb::rv_policy::move)
      .def_prop_ro("v_t", [](Simulator& s) { return node_rates(s, false); }, nb::rv_policy::move)
      .def_prop_ro("u_t", [](Simulator& s) { return node_rates(s, true); }, nb::rv_policy::move);
}
