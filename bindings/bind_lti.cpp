// servoloop._core.lti: state-space models, analysis, design, discretization, time responses and
// observers. Thin: numpy in/out, python-control's argument names; python/servoloop/lti.py adds
// the python-control calling conventions on top.
#include <pybind11/complex.h>
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bind.hpp"
#include "servoloop/lti/analysis.hpp"
#include "servoloop/lti/discretize.hpp"
#include "servoloop/lti/observers.hpp"
#include "servoloop/lti/place.hpp"
#include "servoloop/lti/response.hpp"
#include "servoloop/lti/riccati.hpp"
#include "servoloop/lti/state_space.hpp"

namespace py = pybind11;
using namespace py::literals;

namespace servoloop::bindings {

namespace {

using lti::ComplexVector;
using lti::Matrix;
using lti::Vector;

Matrix or_empty(const std::optional<Matrix>& M) { return M ? *M : Matrix(); }

void bind_models(py::module_& m) {
  py::class_<lti::StateSpace>(m, "StateSpace",
                              "x' = A x + B u, y = C x + D u (continuous, dt=None) or discrete "
                              "with sample time dt [s]")
      .def(py::init([](Matrix A, Matrix B, std::optional<Matrix> C, std::optional<Matrix> D,
                       std::optional<double> dt) {
             return lti::StateSpace(std::move(A), std::move(B), or_empty(C), or_empty(D), dt);
           }),
           "A"_a, "B"_a, "C"_a = py::none(), "D"_a = py::none(), "dt"_a = py::none())
      .def_readwrite("A", &lti::StateSpace::A)
      .def_readwrite("B", &lti::StateSpace::B)
      .def_readwrite("C", &lti::StateSpace::C)
      .def_readwrite("D", &lti::StateSpace::D)
      .def_readwrite("dt", &lti::StateSpace::dt, "sample time [s], None if continuous")
      .def_property_readonly("nstates", &lti::StateSpace::nstates)
      .def_property_readonly("ninputs", &lti::StateSpace::ninputs)
      .def_property_readonly("noutputs", &lti::StateSpace::noutputs)
      .def("isdtime", &lti::StateSpace::is_discrete, "True for a discrete-time model")
      .def("poles", [](const lti::StateSpace& s) { return lti::poles(s); }, "eigenvalues of A")
      .def("is_stable", [](const lti::StateSpace& s, double margin) { return lti::is_stable(s, margin); },
           "margin"_a = 0.0, "max Re(p) < -margin (continuous) or max |p| < 1 - margin")
      .def("__repr__", [](const lti::StateSpace& s) {
        return "<StateSpace n=" + std::to_string(s.nstates()) + " m=" + std::to_string(s.ninputs()) +
               " p=" + std::to_string(s.noutputs()) +
               (s.dt ? " dt=" + std::to_string(*s.dt) : std::string(" continuous")) + ">";
      });
  m.def("poles", &lti::poles, "sys"_a, "eigenvalues of A, sorted");
  m.def("is_stable", &lti::is_stable, "sys"_a, "margin"_a = 0.0);
  m.def("equilibrium",
        [](const lti::StateSpace& s, const Vector& u) {
          const lti::Equilibrium e = lti::equilibrium(s, u);
          return py::make_tuple(e.x, e.nullspace, e.exists);
        },
        "sys"_a, "u"_a, "(x, nullspace, exists): all equilibria are x + nullspace @ z");
  m.def("setpoint_response",
        [](const lti::StateSpace& s, const Matrix& K, const Vector& xd) {
          const lti::SetpointResponse r = lti::setpoint_response(s, K, xd);
          return py::make_tuple(r.x_ss, r.error);
        },
        "sys"_a, "K"_a, "x_d"_a, "(x_ss, error) of u = K (x_d - x) held at x_d");
  m.def("feedforward", &lti::feedforward, "sys"_a, "x_d"_a,
        "u_ff with A x_d + B u_ff = 0 (x_d = A x_d + B u_ff discrete)");
}

void bind_analysis(py::module_& m) {
  m.def("ctrb", &lti::ctrb, "A"_a, "B"_a);
  m.def("obsv", &lti::obsv, "A"_a, "C"_a);
  m.def("uncontrollable_modes", &lti::uncontrollable_modes, "A"_a, "B"_a, "tol"_a = -1.0);
  m.def("unobservable_modes", &lti::unobservable_modes, "A"_a, "C"_a, "tol"_a = -1.0);
  m.def("is_controllable", &lti::is_controllable, "A"_a, "B"_a, "tol"_a = -1.0);
  m.def("is_observable", &lti::is_observable, "A"_a, "C"_a, "tol"_a = -1.0);
  m.def("is_stabilizable", &lti::is_stabilizable, "A"_a, "B"_a, "discrete"_a = false, "tol"_a = -1.0);
  m.def("is_detectable", &lti::is_detectable, "A"_a, "C"_a, "discrete"_a = false, "tol"_a = -1.0);
  m.def("pbh_margin", &lti::pbh_margin, "A"_a, "B"_a, "eigenvalue"_a);
  m.def("controllability_staircase",
        [](const Matrix& A, const Matrix& B, double tol) {
          const lti::Staircase s = lti::controllability_staircase(A, B, tol);
          return py::make_tuple(s.A, s.B, s.Q, s.ncontrollable);
        },
        "A"_a, "B"_a, "tol"_a = -1.0, "(Abar, Bbar, Q, ncontrollable)");
}

void bind_design(py::module_& m) {
  m.def("poly", &lti::poly, "roots"_a);
  m.def("acker", &lti::acker, "A"_a, "B"_a, "poles"_a);
  m.def("place", &lti::place, "A"_a, "B"_a, "poles"_a, "max_iterations"_a = 50);
  auto riccati = [](const lti::RiccatiSolution& s) { return py::make_tuple(s.X, s.L, s.G); };
  m.def("care",
        [riccati](const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                  std::optional<Matrix> S) { return riccati(lti::care(A, B, Q, R, or_empty(S))); },
        "A"_a, "B"_a, "Q"_a, "R"_a, "S"_a = py::none(), "(X, L, G)");
  m.def("dare",
        [riccati](const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                  std::optional<Matrix> S) { return riccati(lti::dare(A, B, Q, R, or_empty(S))); },
        "A"_a, "B"_a, "Q"_a, "R"_a, "S"_a = py::none(), "(X, L, G)");
  m.def("care_residual",
        [](const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R, const Matrix& X,
           std::optional<Matrix> S) { return lti::care_residual(A, B, Q, R, or_empty(S), X); },
        "A"_a, "B"_a, "Q"_a, "R"_a, "X"_a, "S"_a = py::none());
  m.def("dare_residual",
        [](const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R, const Matrix& X,
           std::optional<Matrix> S) { return lti::dare_residual(A, B, Q, R, or_empty(S), X); },
        "A"_a, "B"_a, "Q"_a, "R"_a, "X"_a, "S"_a = py::none());
  m.def("lyap", &lti::lyap, "A"_a, "Q"_a, "X with A X + X A' + Q = 0");
  m.def("dlyap", &lti::dlyap, "A"_a, "Q"_a, "X with A X A' - X + Q = 0");
  auto lqr_tuple = [](const lti::LqrResult& r) { return py::make_tuple(r.K, r.S, r.E); };
  m.def("lqr",
        [lqr_tuple](const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                    std::optional<Matrix> N) { return lqr_tuple(lti::lqr(A, B, Q, R, or_empty(N))); },
        "A"_a, "B"_a, "Q"_a, "R"_a, "N"_a = py::none(), "(K, S, E)");
  m.def("dlqr",
        [lqr_tuple](const Matrix& A, const Matrix& B, const Matrix& Q, const Matrix& R,
                    std::optional<Matrix> N) { return lqr_tuple(lti::dlqr(A, B, Q, R, or_empty(N))); },
        "A"_a, "B"_a, "Q"_a, "R"_a, "N"_a = py::none(), "(K, S, E)");
  auto lqe_tuple = [](const lti::LqeResult& r) { return py::make_tuple(r.L, r.P, r.E); };
  m.def("lqe",
        [lqe_tuple](const Matrix& A, const Matrix& G, const Matrix& C, const Matrix& QN,
                    const Matrix& RN, std::optional<Matrix> NN) {
          return lqe_tuple(lti::lqe(A, G, C, QN, RN, or_empty(NN)));
        },
        "A"_a, "G"_a, "C"_a, "QN"_a, "RN"_a, "NN"_a = py::none(), "(L, P, E)");
  m.def("dlqe",
        [lqe_tuple](const Matrix& A, const Matrix& G, const Matrix& C, const Matrix& QN,
                    const Matrix& RN, const std::string& gain, std::optional<Matrix> NN) {
          if (gain != "predictor" && gain != "filter") {
            throw ConfigError("dlqe: gain must be 'predictor' or 'filter', got '" + gain + "'");
          }
          const auto g = gain == "filter" ? lti::KalmanGain::kFilter : lti::KalmanGain::kPredictor;
          return lqe_tuple(lti::dlqe(A, G, C, QN, RN, g, or_empty(NN)));
        },
        "A"_a, "G"_a, "C"_a, "QN"_a, "RN"_a, "gain"_a = "predictor", "NN"_a = py::none(),
        "(L, P, E); gain='filter' returns MATLAB's M (L = A M)");
}

void bind_time(py::module_& m) {
  m.def("c2d",
        [](const lti::StateSpace& s, double dt, const std::string& method,
           std::optional<double> prewarp) {
          return lti::c2d(s, dt, lti::parse_c2d_method(method), prewarp);
        },
        "sys"_a, "dt"_a, "method"_a = "zoh", "prewarp_frequency"_a = py::none());
  m.def("expm", &lti::expm, "M"_a);
  m.def("van_loan",
        [](const Matrix& A, const Matrix& Qc, double dt) {
          const lti::DiscreteNoise d = lti::van_loan(A, Qc, dt);
          return py::make_tuple(d.Ad, d.Qd);
        },
        "A"_a, "Qc"_a, "dt"_a, "(Ad, Qd) for white noise of spectral density Qc");
  m.def("lsim",
        [](const lti::StateSpace& s, const Matrix& U, const Vector& t, std::optional<Vector> x0) {
          py::gil_scoped_release release;
          lti::SimulationResult r = lti::lsim(s, U, t, x0 ? *x0 : Vector());
          return std::make_pair(std::move(r.y), std::move(r.x));
        },
        "sys"_a, "U"_a, "T"_a, "X0"_a = py::none(), "(y, x), rows are time points");
  m.def("step_info",
        [](const lti::StateSpace& s, double thr, double lo, double hi, Eigen::Index input,
           Eigen::Index output) {
          lti::StepInfo i;
          {
            py::gil_scoped_release release;
            i = lti::step_info(s, thr, lo, hi, input, output);
          }
          py::dict d;
          d["RiseTime"] = i.rise_time;
          d["SettlingTime"] = i.settling_time;
          d["SettlingMin"] = i.settling_min;
          d["SettlingMax"] = i.settling_max;
          d["Overshoot"] = i.overshoot;
          d["Undershoot"] = i.undershoot;
          d["Peak"] = i.peak;
          d["PeakTime"] = i.peak_time;
          d["SteadyStateValue"] = i.steady_state_value;
          return d;
        },
        "sys"_a, "SettlingTimeThreshold"_a = 0.02, "rise_low"_a = 0.1, "rise_high"_a = 0.9,
        "input"_a = 0, "output"_a = 0);
}

void bind_observers(py::module_& m) {
  using lti::VectorRef;
  py::class_<lti::Luenberger>(m, "Luenberger", "x <- A x + B u + L (y - C x - D u)")
      .def(py::init<Matrix, Matrix, Matrix, Matrix, Vector, Matrix>(), "A"_a, "B"_a, "C"_a, "L"_a,
           "x0"_a = Vector(), "D"_a = Matrix())
      .def("step", &lti::Luenberger::step, "u"_a, "y"_a)
      .def("reset", &lti::Luenberger::reset, "x0"_a)
      .def_property_readonly("x", &lti::Luenberger::x)
      .def_property_readonly("L", &lti::Luenberger::L)
      .def_property_readonly("rejected", &lti::Luenberger::rejected);
  py::class_<lti::KalmanFilter>(m, "KalmanFilter")
      .def(py::init<Matrix, Matrix, Matrix, Matrix, Matrix, Vector, Matrix>(), "A"_a, "B"_a, "C"_a,
           "Q"_a, "R"_a, "x0"_a, "P0"_a)
      .def("predict", &lti::KalmanFilter::predict, "u"_a)
      .def("update", &lti::KalmanFilter::update, "y"_a)
      .def_property_readonly("x", &lti::KalmanFilter::x)
      .def_property_readonly("P", &lti::KalmanFilter::P)
      .def_property_readonly("K", &lti::KalmanFilter::K)
      .def_property_readonly("rejected", &lti::KalmanFilter::rejected);
  py::class_<lti::SteadyStateKalmanFilter>(m, "SteadyStateKalmanFilter")
      .def(py::init<Matrix, Matrix, Matrix, Matrix, Vector>(), "A"_a, "B"_a, "C"_a, "M"_a,
           "x0"_a = Vector())
      .def_static("from_noise", &lti::SteadyStateKalmanFilter::from_noise, "A"_a, "B"_a, "C"_a,
                  "G"_a, "QN"_a, "RN"_a, "x0"_a = Vector())
      .def("predict", &lti::SteadyStateKalmanFilter::predict, "u"_a)
      .def("update", &lti::SteadyStateKalmanFilter::update, "y"_a)
      .def_property_readonly("x", &lti::SteadyStateKalmanFilter::x)
      .def_property_readonly("M", &lti::SteadyStateKalmanFilter::M)
      .def_property_readonly("rejected", &lti::SteadyStateKalmanFilter::rejected);
  py::class_<lti::AlphaBetaParams>(m, "AlphaBetaParams")
      .def(py::init([](double dt_s, double alpha, double beta, double gamma) {
             return lti::AlphaBetaParams{dt_s, alpha, beta, gamma};
           }),
           "dt_s"_a, "alpha"_a, "beta"_a, "gamma"_a = 0.0)
      .def_readwrite("dt_s", &lti::AlphaBetaParams::dt_s)
      .def_readwrite("alpha", &lti::AlphaBetaParams::alpha)
      .def_readwrite("beta", &lti::AlphaBetaParams::beta)
      .def_readwrite("gamma", &lti::AlphaBetaParams::gamma);
  m.def("alpha_beta_gains", &lti::alpha_beta_gains, "dt_s"_a, "accel_std"_a, "quantization_rad"_a);
  m.def("alpha_beta_gamma_gains", &lti::alpha_beta_gamma_gains, "dt_s"_a, "jerk_std"_a,
        "quantization_rad"_a);
  py::class_<lti::AlphaBetaFilter>(m, "AlphaBetaFilter")
      .def(py::init<const lti::AlphaBetaParams&, double>(), "params"_a, "position_rad"_a = 0.0)
      .def("step", &lti::AlphaBetaFilter::step, "position_rad"_a)
      .def("reset", &lti::AlphaBetaFilter::reset, "position_rad"_a, "velocity_rad_s"_a = 0.0)
      .def_property_readonly("position", &lti::AlphaBetaFilter::position)
      .def_property_readonly("velocity", &lti::AlphaBetaFilter::velocity)
      .def_property_readonly("acceleration", &lti::AlphaBetaFilter::acceleration)
      .def_property_readonly("rejected", &lti::AlphaBetaFilter::rejected);
  py::class_<lti::DisturbanceObserver>(m, "DisturbanceObserver")
      .def(py::init<double, double, double, double>(), "inertia_kgm2"_a, "damping_nms"_a, "dt_s"_a,
           "bandwidth_rad_s"_a)
      .def("step", &lti::DisturbanceObserver::step, "torque_nm"_a, "position_rad"_a)
      .def_property_readonly("position", &lti::DisturbanceObserver::position)
      .def_property_readonly("velocity", &lti::DisturbanceObserver::velocity)
      .def_property_readonly("load_torque", &lti::DisturbanceObserver::load_torque);
}

}  // namespace

void bind_lti(py::module_& m) {
  py::module_ lti = m.def_submodule("lti", "linear systems: analysis, design, observers");
  static py::exception<lti::DesignError> design_error(lti, "DesignError", m.attr("Error").ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const lti::DesignError& e) {
      PyErr_SetString(design_error.ptr(), e.what());  // works on pybind11 2.10 .. 3.x
    }
  });
  bind_models(lti);
  bind_analysis(lti);
  bind_design(lti);
  bind_time(lti);
  bind_observers(lti);
}

}  // namespace servoloop::bindings
