// Small helpers shared by the unit tests (test-only; never linked into a product binary):
// per-process temporary paths and message checks (whole-file reads: ReadFileToString in
// common/file_util.h).
//
//   // TempDir()/inkcell_recipe_<pid>_bad.json
//   const std::string path = test::TempPath("recipe", "bad.json");
//   EXPECT_TRUE(test::Contains(test::Msg(status), "radius_min_mm"));
//
// They live in one header so that test files built together (a unity build) do not each define
// their own copy.
#pragma once

#include <unistd.h>

#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "gtest/gtest.h"

namespace inkcell::test {

/// A path under the test's temporary directory, unique per process and `tag` (parallel test
/// binaries never share a file): TempDir()/inkcell_<tag>_<pid>_<leaf>.
inline std::string TempPath(absl::string_view tag, absl::string_view leaf) {
  return absl::StrCat(::testing::TempDir(), "inkcell_", tag, "_", ::getpid(), "_", leaf);
}

/// True when `part` occurs in `text`.
inline bool Contains(absl::string_view text, absl::string_view part) {
  return text.find(part) != absl::string_view::npos;
}

/// The status' message as a string (for matchers).
inline std::string Msg(const absl::Status& s) { return std::string(s.message()); }

}  // namespace inkcell::test
