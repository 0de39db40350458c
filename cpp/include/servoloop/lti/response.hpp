#pragma once
// Time responses: exact zero-order-hold simulation and step-response metrics computed on the
// continuous response by root finding (not read off a time grid).
#include <limits>

#include "servoloop/lti/state_space.hpp"

namespace servoloop::lti {

/// Simulated outputs and states, one row per time point.
struct SimulationResult {
  Matrix y;  ///< len(t) x p
  Matrix x;  ///< len(t) x n
};

/// Response to the input samples U (len(t) x m) held constant between the increasing times t [s]
/// (exact for continuous LTI: no integration error), from x0 (empty = zero). For a discrete sys
/// the rows of U are u[k] and t only sets the number of steps.
SimulationResult lsim(const StateSpace& sys, const Matrix& U, const Vector& t, const Vector& x0 = {});

/// python-control's step_info fields [s for times, % for overshoot/undershoot].
struct StepInfo {
  double rise_time = std::numeric_limits<double>::quiet_NaN();
  double settling_time = std::numeric_limits<double>::quiet_NaN();
  double settling_min = std::numeric_limits<double>::quiet_NaN();
  double settling_max = std::numeric_limits<double>::quiet_NaN();
  double overshoot = std::numeric_limits<double>::quiet_NaN();
  double undershoot = std::numeric_limits<double>::quiet_NaN();
  double peak = std::numeric_limits<double>::quiet_NaN();
  double peak_time = std::numeric_limits<double>::quiet_NaN();  ///< inf if only approached
  double steady_state_value = std::numeric_limits<double>::quiet_NaN();
};

/// Step metrics of output `output` to a unit step on input `input` of a stable continuous sys:
/// every crossing and extremum is located by bracketed root finding on the exact response.
StepInfo step_info(const StateSpace& sys, double settling_threshold = 0.02,
                   double rise_low = 0.1, double rise_high = 0.9, Eigen::Index input = 0,
                   Eigen::Index output = 0);

}  // namespace servoloop::lti
