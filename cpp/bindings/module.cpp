// Thin nanobind layer: numpy in and out, the GIL released while the core steps.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <string>

#include "arrays.hpp"
#include "softarm/auto_solver.hpp"
#include "softarm/stepper.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace softarm;
using namespace softarm::bindings;

void bind_controller(nb::module_& m);  // cpp/bindings/controller.cpp

namespace {

Vec3 finite3(const char* name, const Vec3& v) {
  if (!v.allFinite()) throw InvalidArgument(std::string(name) + " must be finite");
  return v;
}

RodModel make_model(double length, int N, const std::string& shape, Vec1 dim_a, Vec1 dim_b, double E,
                    double G, double rho, double tau, nb::object b_se, nb::object b_bt,
                    nb::object v_star, nb::object u_star, const Vec3& p0, const Mat3& R0,
                    double shear_coefficient) {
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
  s.shear_coefficient = shear_coefficient;
  if (N < 4) throw InvalidArgument("N (number of intervals, ds = L/N) must be >= 4");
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
  static const char* names[] = {"shooting", "multiple_shooting", "collocation"};
  d["solver"] = names[static_cast<int>(r.method)];
  d["segments"] = r.segments;
  d["sensitivity_exponent"] = r.sensitivity;
  d["substeps"] = r.substeps;
  d["jacobian_updates"] = r.jacobian_updates;
  d["arc_length_scheme"] = r.staggered ? "staggered" : r.trapezoidal ? "trapezoidal" : "rk4";
  return d;
}

PyObject* convergence_error_type = nullptr;

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "softarm C++ core: Cosserat rod dynamics (Section 3.1.1 of the dissertation)";
  // A RuntimeError subclass whose instances carry the failure's numbers as attributes.
  convergence_error_type = PyErr_NewExceptionWithDoc(
      "softarm._core.ConvergenceError",
      "A boundary-value solve did not converge. Attributes: residual (scaled max-norm), t [s], "
      "iterations, flag, solver, advice.",
      PyExc_RuntimeError, nullptr);
  m.attr("ConvergenceError") = nb::handle(convergence_error_type);
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const ConvergenceError& e) {
      nb::object err = nb::handle(convergence_error_type)(nb::str(e.what()));
      err.attr("residual") = e.residual;
      err.attr("t") = e.t;
      err.attr("iterations") = e.iterations;
      err.attr("flag") = e.flag;
      err.attr("solver") = nb::str(e.solver.c_str());
      err.attr("advice") = nb::str(e.advice.c_str());
      PyErr_SetObject(convergence_error_type, err.ptr());
    }
  });
  bind_controller(m);

  nb::class_<RodModel>(m, "RodModel")
      .def_prop_ro("N", &RodModel::N)
      .def_prop_ro("length", [](const RodModel& r) { return r.spec().length; })
      .def_prop_ro("ds", &RodModel::ds)
      .def_prop_ro("alpha_c", &RodModel::alpha_c)
      .def_prop_ro("shear_coefficient", &RodModel::shear_coefficient,
                   "Timoshenko shear coefficient kappa of K_se = diag(kappa G A, kappa G A, E A).")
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
        "p0"_a, "R0"_a, "shear_coefficient"_a = 0.0, "Build a validated rod model; node arrays have N+1 rows.");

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
        CollocationOptions co;
        co.tol = tol;
        co.max_iterations = max_iterations;
        co.segments = segments;
        if (solver == "collocation_trapezoidal") co.scheme = ArcLengthScheme::Trapezoidal;
        if (solver == "collocation_staggered") co.scheme = ArcLengthScheme::Staggered;
        if (solver == "collocation" || solver == "collocation_trapezoidal" || solver == "collocation_staggered")
          bs = std::make_unique<CollocationSolver>(co);
        else if (solver == "auto") bs = std::make_unique<AutoSolver>(o, mo, co);
        else if (!bs)
          throw InvalidArgument("solver must be 'auto', 'shooting', 'multiple_shooting', 'collocation', "
                                "'collocation_trapezoidal' or 'collocation_staggered', got '" + solver + "'");
        new (self) Simulator(model, dt, alpha, std::move(bs));
        self->set_solver_name(solver, segments);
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
      .def("solve_static_at", [](Simulator& s, double load_scale, const Eigen::Matrix<double, 6, 1>& guess,
                                 double max_turn) {
        Eigen::Matrix<double, 6, 1> x = guess;
        SolveReport r;
        double turn = 0.0;
        {
          nb::gil_scoped_release nogil;
          r = s.solve_static_at(load_scale, x, max_turn, &turn);
        }
        nb::dict d = report_dict(r);
        d["turn"] = turn;
        return nb::make_tuple(d, x);
      }, "load_scale"_a, "guess"_a, "max_turn"_a = INFINITY,
         "One static solve at load_scale x the loads from the scaled base unknowns; returns "
         "(report with 'turn' [rad], x). Commits the state only when converged and no node frame "
         "turned by more than max_turn; never raises ConvergenceError.")
      .def_prop_ro("solver_name", &Simulator::solver_name)
      .def_prop_ro("n_terms", &Simulator::n_terms, "Number of attached per-node terms (controllers).")
      .def("reset", &Simulator::reset, "t"_a = 0.0)
      .def_prop_rw("max_substeps", &Simulator::max_substeps, &Simulator::set_max_substeps,
                   "A failed step is retried in 2, 4, .. up to this many substeps (1: off).")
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
                     // Square-law drag dissipates only for a positive semidefinite C.
                     const Eigen::SelfAdjointEigenSolver<Mat3> es(0.5 * (C + C.transpose()));
                     if (es.eigenvalues().minCoeff() < 0)
                       throw InvalidArgument("drag must be >= 0 (positive semidefinite C [kg/m^2]); "
                                             "negative drag injects energy");
                     s.workspace().env.drag = C;
                   })
      .def_prop_rw("tip_force", [](Simulator& s) { return s.workspace().tip.force; },
                   [](Simulator& s, const Vec3& f) { s.workspace().tip.force = finite3("tip_force", f); })
      .def_prop_rw("tip_moment", [](Simulator& s) { return s.workspace().tip.moment; },
                   [](Simulator& s, const Vec3& f) { s.workspace().tip.moment = finite3("tip_moment", f); })
      .def_prop_rw("tip_follower_force", [](Simulator& s) { return s.workspace().tip.follower_force; },
                   [](Simulator& s, const Vec3& f) {
                     s.workspace().tip.follower_force = finite3("tip_follower_force", f);
                   })
      .def_prop_rw("tip_follower_moment", [](Simulator& s) { return s.workspace().tip.follower_moment; },
                   [](Simulator& s, const Vec3& f) {
                     s.workspace().tip.follower_moment = finite3("tip_follower_moment", f);
                   })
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
