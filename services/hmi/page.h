// The operator page's static files, compiled into inkcell-hmi: one HTML page, its stylesheet
// and its script (no framework, no inline script: the page's Content-Security-Policy allows
// 'self' only). Laid out for a 1280 × 800 panel.
#pragma once

#include "absl/strings/string_view.h"

namespace inkcell::hmi {

absl::string_view PageHtml();
absl::string_view PageCss();
absl::string_view PageJs();

}  // namespace inkcell::hmi
