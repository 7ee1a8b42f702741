#include "sim/ecat/cia402_drive.h"

#include <algorithm>
#include <cmath>

namespace inkcell::ecat_sim {

namespace {

// Controlword commands (mask, value), CiA 402 / Beckhoff SSC.
bool IsShutdown(std::uint16_t cw) { return (cw & 0x87) == 0x06; }
bool IsSwitchOn(std::uint16_t cw) { return (cw & 0x8F) == 0x07; }  // = disable operation
bool IsEnableOperation(std::uint16_t cw) { return (cw & 0x8F) == 0x0F; }
bool IsDisableVoltage(std::uint16_t cw) { return (cw & 0x82) == 0x00; }
bool IsQuickStop(std::uint16_t cw) { return (cw & 0x86) == 0x02; }

std::int32_t ClampToI32(double v) {
  return static_cast<std::int32_t>(std::clamp(std::llround(v), static_cast<long long>(INT32_MIN),
                                              static_cast<long long>(INT32_MAX)));
}

}  // namespace

const char* Cia402StateName(Cia402State s) {
  switch (s) {
    case Cia402State::kNotReadyToSwitchOn:
      return "Not ready to switch on";
    case Cia402State::kSwitchOnDisabled:
      return "Switch on disabled";
    case Cia402State::kReadyToSwitchOn:
      return "Ready to switch on";
    case Cia402State::kSwitchedOn:
      return "Switched on";
    case Cia402State::kOperationEnabled:
      return "Operation enabled";
    case Cia402State::kQuickStopActive:
      return "Quick stop active";
    case Cia402State::kFaultReactionActive:
      return "Fault reaction active";
    case Cia402State::kFault:
      return "Fault";
  }
  return "unknown";
}

Cia402Drive::Cia402Drive(const Cia402DriveParams& params)
    : params_(params), rng_(params.seed, params.stream) {
  pos_ = params.initial_position_counts;
  demand_ = pos_;
  reported_ = ClampToI32(pos_);
}

std::uint16_t Cia402Drive::statusword() const {
  std::uint16_t s = 0;
  switch (state_) {
    case Cia402State::kNotReadyToSwitchOn:
      s = 0x00;
      break;
    case Cia402State::kSwitchOnDisabled:
      s = 0x40;
      break;
    case Cia402State::kReadyToSwitchOn:
      s = 0x21 | sw::kVoltageEnabled;
      break;
    case Cia402State::kSwitchedOn:
      s = 0x23 | sw::kVoltageEnabled;
      break;
    case Cia402State::kOperationEnabled:
      s = 0x27 | sw::kVoltageEnabled;
      break;
    case Cia402State::kQuickStopActive:
      s = 0x07 | sw::kVoltageEnabled;
      break;
    case Cia402State::kFaultReactionActive:
      s = 0x0F | sw::kVoltageEnabled;
      break;
    case Cia402State::kFault:
      s = 0x08;
      break;
  }
  s |= sw::kRemote;
  if (state_ == Cia402State::kOperationEnabled && settings_.mode == 8 && !stalled_) {
    s |= sw::kFollowing;
  }
  if (limited_) s |= sw::kInternalLimit;
  if (following_error_bit_) s |= sw::kFollowingError;
  return s;
}

void Cia402Drive::CommunicationLost() {
  if (state_ == Cia402State::kOperationEnabled || state_ == Cia402State::kQuickStopActive) {
    EnterFaultReaction(drive_error::kCommunication);
  }
}

void Cia402Drive::EnterFaultReaction(std::uint16_t code) {
  error_code_ = code;
  state_ = Cia402State::kFaultReactionActive;
}

void Cia402Drive::Decelerate(double dt_s) {
  const double dv = settings_.quick_stop_decel * dt_s;
  if (std::abs(vel_) <= dv) {
    pos_ += 0.5 * vel_ * dt_s;
    vel_ = 0.0;
  } else {
    const double v1 = vel_ - std::copysign(dv, vel_);
    pos_ += 0.5 * (vel_ + v1) * dt_s;
    vel_ = v1;
  }
}

void Cia402Drive::Step(std::uint16_t cw, std::int32_t target, double dt_s) {
  const bool reset_edge = (cw & 0x80) && !(last_controlword_ & 0x80);
  last_controlword_ = cw;
  if (pending_fault_ != 0) {
    if (state_ != Cia402State::kFault && state_ != Cia402State::kFaultReactionActive) {
      EnterFaultReaction(pending_fault_);
    }
    pending_fault_ = 0;
  }

  const Cia402State before = state_;
  switch (state_) {
    case Cia402State::kNotReadyToSwitchOn:  // 0, 1: self-test done
      state_ = Cia402State::kSwitchOnDisabled;
      break;
    case Cia402State::kSwitchOnDisabled:
      if (IsShutdown(cw)) state_ = Cia402State::kReadyToSwitchOn;  // 2
      break;
    case Cia402State::kReadyToSwitchOn:
      if (IsDisableVoltage(cw) || IsQuickStop(cw)) {
        state_ = Cia402State::kSwitchOnDisabled;  // 7
      } else if (IsSwitchOn(cw) || IsEnableOperation(cw)) {
        state_ = Cia402State::kSwitchedOn;  // 3 (enable operation continues with 4 next cycle)
      }
      break;
    case Cia402State::kSwitchedOn:
      if (IsDisableVoltage(cw) || IsQuickStop(cw)) {
        state_ = Cia402State::kSwitchOnDisabled;  // 10
      } else if (IsShutdown(cw)) {
        state_ = Cia402State::kReadyToSwitchOn;  // 6
      } else if (IsEnableOperation(cw)) {
        state_ = Cia402State::kOperationEnabled;  // 4
      }
      break;
    case Cia402State::kOperationEnabled:
      if (IsDisableVoltage(cw)) {
        state_ = Cia402State::kSwitchOnDisabled;  // 9
      } else if (IsQuickStop(cw)) {
        state_ = Cia402State::kQuickStopActive;  // 11
      } else if (IsShutdown(cw)) {
        state_ = Cia402State::kReadyToSwitchOn;  // 8
      } else if (IsSwitchOn(cw)) {
        state_ = Cia402State::kSwitchedOn;  // 5
      }
      break;
    case Cia402State::kQuickStopActive:
      if (IsDisableVoltage(cw)) {
        state_ = Cia402State::kSwitchOnDisabled;  // 12
      } else if (settings_.quick_stop_option >= 5 && settings_.quick_stop_option <= 8 &&
                 IsEnableOperation(cw)) {
        state_ = Cia402State::kOperationEnabled;  // 16
      }
      break;
    case Cia402State::kFaultReactionActive:
      break;  // 14 below, at standstill
    case Cia402State::kFault:
      if (reset_edge) {  // 15
        state_ = Cia402State::kSwitchOnDisabled;
        error_code_ = 0;
        following_error_bit_ = false;
      }
      break;
  }
  if (state_ == Cia402State::kOperationEnabled && before != Cia402State::kOperationEnabled) {
    fe_time_s_ = 0.0;
  }

  // Motion.
  limited_ = false;
  const bool csp = state_ == Cia402State::kOperationEnabled && settings_.mode == 8;
  if (stalled_) {
    vel_ = 0.0;
    demand_ = csp ? std::clamp<double>(target, settings_.limit_min, settings_.limit_max) : pos_;
  } else if (csp) {
    double t = target;
    if (t < settings_.limit_min || t > settings_.limit_max) {
      t = std::clamp<double>(t, settings_.limit_min, settings_.limit_max);
      limited_ = true;
    }
    demand_ = t;
    const double alpha = 1.0 - std::exp(-dt_s / params_.time_constant_s);
    double step = (t - pos_) * alpha;
    const double max_step = settings_.velocity_limit * dt_s;
    step = std::clamp(step, -max_step, max_step);
    pos_ += step;
    vel_ = step / dt_s;
  } else if (state_ == Cia402State::kQuickStopActive ||
             state_ == Cia402State::kFaultReactionActive ||
             state_ == Cia402State::kOperationEnabled) {
    Decelerate(dt_s);  // quick stop / fault reaction ramp; an enabled drive outside CSP holds
    demand_ = pos_;
  } else {
    vel_ = 0.0;  // power stage off: brake
    demand_ = pos_;
  }

  // Automatic transitions at standstill.
  if (vel_ == 0.0) {
    if (state_ == Cia402State::kFaultReactionActive) {
      state_ = Cia402State::kFault;  // 14
    } else if (state_ == Cia402State::kQuickStopActive && settings_.quick_stop_option >= 0 &&
               settings_.quick_stop_option <= 4) {
      state_ = Cia402State::kSwitchOnDisabled;  // 12
    }
  }
  if (state_ == Cia402State::kQuickStopActive && settings_.quick_stop_option == 0) {
    vel_ = 0.0;
    state_ = Cia402State::kSwitchOnDisabled;  // option 0: disable drive function at once
  }

  reported_ = ClampToI32(pos_ + params_.noise_counts * rng_.Gaussian());
  const double err = demand_ - static_cast<double>(reported_);
  following_error_ = ClampToI32(err);

  // Following-error monitoring (CSP, enabled).
  if (csp && settings_.following_error_window != 0xFFFFFFFFu) {
    if (std::abs(demand_ - pos_) > static_cast<double>(settings_.following_error_window)) {
      fe_time_s_ += dt_s;
      if (fe_time_s_ * 1000.0 > settings_.following_error_timeout_ms + 1e-9) {
        following_error_bit_ = true;
        EnterFaultReaction(drive_error::kFollowingError);
      }
    } else {
      fe_time_s_ = 0.0;
    }
  }
}

}  // namespace inkcell::ecat_sim
