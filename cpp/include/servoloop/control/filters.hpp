#pragma once
// The signal filters of servoloop::control (docs/filters.md): first-order low-pass, moving
// average, and biquads (Butterworth low-pass, notch). Each processes one signal per object,
// noexcept and allocation-free per sample; use one object per joint.
#include "servoloop/control/biquad.hpp"
#include "servoloop/control/first_order_low_pass.hpp"
#include "servoloop/control/moving_average.hpp"
