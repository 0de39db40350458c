#pragma once
// Error model (DESIGN.md "Errors"): setup and configuration throw exceptions rooted at
// servoloop::Error; nothing on the real-time path throws.
#include <stdexcept>
#include <string>

namespace servoloop {

/// Root of every exception servoloop throws during setup (never inside the control loop).
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Invalid configuration: the message names file:line or key path and what would be accepted.
class ConfigError : public Error {
 public:
  using Error::Error;
};

/// A CAN socket or bus operation failed (open, bind, filter, send/receive outside the loop).
class CanError : public Error {
 public:
  using Error::Error;
};

/// A drive protocol was violated (malformed frame, unexpected reply) during setup.
class ProtocolError : public Error {
 public:
  using Error::Error;
};

/// A bounded wait outside the loop ran out (drive did not answer, daemon did not reply).
class TimeoutError : public Error {
 public:
  using Error::Error;
};

/// Real-time setup failed where it was required (clock, thread creation).
class RealtimeError : public Error {
 public:
  using Error::Error;
};

}  // namespace servoloop
