// The flags several `inkcell` subcommands take, defined once (Abseil flags are process-wide):
// --out, --seed, --pattern, --units, --recipe, --nan, --quiet, --cell, --plan, --bus. Each means
// the same thing in every command that takes it; a command words its help for its own case
// (CommandLine::Take with a help text) and sets its own default with absl::SetFlag before parsing
// (--units is auto for scan and plan, mm for simulate-scan). A command's other flags are the
// ABSL_FLAGs defined in its cmd_*.cc. A flag the command does not take is an unknown flag there.
//
//   absl::SetFlag(&FLAGS_units, "auto");
//   CommandLine cl("inkcell scan", "usage: inkcell scan INPUT --out scan.json [flags]\n...");
//   cl.TakeFlagsDefinedIn(__FILE__).Take(FLAGS_out, "output JSON path").Require(FLAGS_out);
//   if (std::optional<int> exit = cl.ParseForMain(argc, argv)) return *exit;
//   const std::string out = absl::GetFlag(FLAGS_out);
#pragma once

#include <cstdint>
#include <string>

#include "absl/flags/declare.h"

ABSL_DECLARE_FLAG(std::string, out);
ABSL_DECLARE_FLAG(std::uint64_t, seed);
ABSL_DECLARE_FLAG(std::string, pattern);
ABSL_DECLARE_FLAG(std::string, units);
ABSL_DECLARE_FLAG(std::string, recipe);
ABSL_DECLARE_FLAG(std::string, nan);
ABSL_DECLARE_FLAG(bool, quiet);
ABSL_DECLARE_FLAG(std::string, cell);
ABSL_DECLARE_FLAG(std::string, plan);
ABSL_DECLARE_FLAG(std::string, bus);
