// The command lines of the two-program commands (command_stage.h): their flags and --help, in
// files of their own (cmd_*_line.cc) so the first program links them without the work (inspect:
// OpenCV; demo: gRPC; trajectory: FCL and the motion planner; execute: the EtherCAT stack).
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
ABSL_DECLARE_FLAG(std::string, grooves);
ABSL_DECLARE_FLAG(std::string, camera);
ABSL_DECLARE_FLAG(std::string, polar_mask);
ABSL_DECLARE_FLAG(std::string, masks);
ABSL_DECLARE_FLAG(bool, no_register);
// inkcell trajectory (cmd_trajectory_line.cc).
ABSL_DECLARE_FLAG(std::string, report);
ABSL_DECLARE_FLAG(std::string, plot);
ABSL_DECLARE_FLAG(std::string, collisions);
ABSL_DECLARE_FLAG(double, ink_speed);
// inkcell execute (cmd_execute_line.cc).
ABSL_DECLARE_FLAG(std::string, trajectory);
ABSL_DECLARE_FLAG(std::string, data_dir);
ABSL_DECLARE_FLAG(std::string, operation_id);
ABSL_DECLARE_FLAG(std::string, record);
ABSL_DECLARE_FLAG(std::int64_t, repeat);
ABSL_DECLARE_FLAG(bool, dry_run);
ABSL_DECLARE_FLAG(bool, move_to_start);
ABSL_DECLARE_FLAG(double, cycle_ms);
ABSL_DECLARE_FLAG(double, reply_timeout_cycles);
ABSL_DECLARE_FLAG(double, overrun_stop_cycles);
ABSL_DECLARE_FLAG(std::int64_t, wkc_error_tolerance);
ABSL_DECLARE_FLAG(double, start_tolerance);
ABSL_DECLARE_FLAG(double, following_error_window);
ABSL_DECLARE_FLAG(std::int64_t, rt_priority);
ABSL_DECLARE_FLAG(std::string, sim_faults);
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
CommandLine TrajectoryCommandLine();
CommandLine ExecuteCommandLine();

}  // namespace inkcell::cli
