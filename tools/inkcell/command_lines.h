// The command lines of the two-program commands (command_stage.h): their flags and --help, in
// files of their own (cmd_*_line.cc) so the first program links them without the work.
#pragma once

#include <cstdint>
#include <string>

#include "absl/flags/declare.h"
#include "common/command_line.h"

// inkcell inspect (cmd_inspect_line.cc).
ABSL_DECLARE_FLAG(std::string, before);
ABSL_DECLARE_FLAG(std::string, after);
ABSL_DECLARE_FLAG(std::string, overlay);
ABSL_DECLARE_FLAG(std::string, model);
ABSL_DECLARE_FLAG(std::string, segmenter);
ABSL_DECLARE_FLAG(double, ball_radius_px);
ABSL_DECLARE_FLAG(double, focal_px);
ABSL_DECLARE_FLAG(std::string, polar_mask);
ABSL_DECLARE_FLAG(std::string, masks);
ABSL_DECLARE_FLAG(bool, no_register);
// inkcell demo (cmd_demo_line.cc).
ABSL_DECLARE_FLAG(std::int64_t, balls);
ABSL_DECLARE_FLAG(std::string, workdir);
ABSL_DECLARE_FLAG(std::string, log_format);
ABSL_DECLARE_FLAG(bool, keep_bus_up);

namespace inkcell::cli {

/// inkcell inspect's command line: usage, its flags and --out, --recipe, --quiet.
CommandLine InspectCommandLine();
/// inkcell demo's command line (sets --bus auto and --seed 1 as its defaults).
CommandLine DemoCommandLine();

}  // namespace inkcell::cli
