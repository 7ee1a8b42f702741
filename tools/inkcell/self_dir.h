// The directory of the running program, where `inkcell` finds its commands' programs.
#pragma once

#include <string>

namespace inkcell::cli {

/// The directory this program was started from (/proc/self/exe), with a trailing '/'; "" when
/// unknown.
std::string SelfDir();

}  // namespace inkcell::cli
