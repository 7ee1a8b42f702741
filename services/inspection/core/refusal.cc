#include "services/inspection/core/refusal.h"

#include <array>

#include "absl/strings/cord.h"
#include "absl/strings/str_cat.h"

namespace inkcell::inspection {
namespace {

constexpr char kRefusalPayload[] = "type.inkcell.dev/inspection.Refusal";
constexpr std::array<Refusal, 11> kAllRefusals = {
    Refusal::kBallNotFound,      Refusal::kBallOutOfView, Refusal::kTooLittleOverlap,
    Refusal::kExposure,          Refusal::kTooBlurred,    Refusal::kNotRegistered,
    Refusal::kDifferentBall,     Refusal::kLowContrast,   Refusal::kGrooveWidth,
    Refusal::kInkEdgeUnresolved, Refusal::kGrooveModel};

}  // namespace

std::string RefusalCode(Refusal r) {
  switch (r) {
    case Refusal::kBallNotFound:
      return "ball_not_found";
    case Refusal::kBallOutOfView:
      return "ball_out_of_view";
    case Refusal::kTooLittleOverlap:
      return "too_little_overlap";
    case Refusal::kExposure:
      return "exposure";
    case Refusal::kTooBlurred:
      return "too_blurred";
    case Refusal::kDifferentBall:
      return "different_ball";
    case Refusal::kLowContrast:
      return "low_contrast";
    case Refusal::kNotRegistered:
      return "not_registered";
    case Refusal::kGrooveWidth:
      return "groove_width";
    case Refusal::kInkEdgeUnresolved:
      return "ink_edge_unresolved";
    case Refusal::kGrooveModel:
      return "groove_model";
  }
  return "unknown";
}

absl::Status Refuse(Refusal r, absl::string_view why) {
  const std::string code = RefusalCode(r);
  absl::Status s = absl::FailedPreconditionError(absl::StrCat("refused (", code, "): ", why));
  s.SetPayload(kRefusalPayload, absl::Cord(code));
  return s;
}

std::optional<Refusal> RefusalOf(const absl::Status& status) {
  const auto p = status.GetPayload(kRefusalPayload);
  if (!p.has_value()) return std::nullopt;
  for (Refusal r : kAllRefusals) {
    if (RefusalCode(r) == std::string(*p)) return r;
  }
  return std::nullopt;
}

}  // namespace inkcell::inspection
