#include "common/metrics/registry.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace inkcell::metrics {

void Counter::Inc(double v) {
  if (!(v >= 0) || std::isinf(v)) return;
  value_.fetch_add(v, std::memory_order_relaxed);
}

void Gauge::Add(double v) { value_.fetch_add(v, std::memory_order_relaxed); }

Histogram::Histogram(std::vector<double> bounds)
    : bounds_(std::move(bounds)), counts_(bounds_.size() + 1, 0) {}

void Histogram::Observe(double v) {
  if (std::isnan(v)) return;
  // Upper bounds are inclusive: v lands in the first bucket whose bound is >= v.
  const std::size_t i = static_cast<std::size_t>(
      std::lower_bound(bounds_.begin(), bounds_.end(), v) - bounds_.begin());
  std::lock_guard<std::mutex> lock(mu_);
  ++counts_[i];
  sum_ += v;
}

Histogram::Snapshot Histogram::snapshot() const {
  Snapshot s;
  s.bounds = bounds_;
  std::lock_guard<std::mutex> lock(mu_);
  std::uint64_t total = 0;
  for (std::uint64_t c : counts_) {
    total += c;
    s.counts.push_back(total);
  }
  s.sum = sum_;
  return s;
}

namespace {

// The text format's escapes: backslash and line feed always, the double quote in label values.
std::string Escape(absl::string_view v, bool quote) {
  std::string out;
  out.reserve(v.size());
  for (char c : v) {
    if (c == '\\' || (quote && c == '"')) {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

}  // namespace

std::string EscapeLabelValue(absl::string_view v) { return Escape(v, true); }
std::string EscapeHelp(absl::string_view v) { return Escape(v, false); }

std::string FormatValue(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
  if (ec != std::errc()) return absl::StrCat(v);
  return std::string(buf, end);
}

enum class MetricKind { kCounter, kGauge, kHistogram, kCallback };

namespace {

const char* KindName(MetricKind k) {
  switch (k) {
    case MetricKind::kCounter:
      return "counter";
    case MetricKind::kHistogram:
      return "histogram";
    default:
      return "gauge";
  }
}

bool IsMetricName(absl::string_view n) {
  if (n.empty()) return false;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char c = n[i];
    const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || c == ':';
    if (!alpha && !(i > 0 && c >= '0' && c <= '9')) return false;
  }
  return true;
}

bool IsLabelName(absl::string_view n) {
  if (n.empty() || absl::StartsWith(n, "__")) return false;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char c = n[i];
    const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    if (!alpha && !(i > 0 && c >= '0' && c <= '9')) return false;
  }
  return true;
}

// `{a="x",b="y"` without the closing brace (extra labels such as le may follow); "" for none.
std::string LabelPairs(const std::vector<std::string>& names,
                       const std::vector<std::string>& values) {
  std::string out;
  for (std::size_t i = 0; i < names.size() && i < values.size(); ++i) {
    absl::StrAppend(&out, i == 0 ? "{" : ",", names[i], "=\"", EscapeLabelValue(values[i]), "\"");
  }
  return out;
}

std::string Line(const std::string& name, const std::string& pairs, double value) {
  return absl::StrCat(name, pairs, pairs.empty() ? "" : "}", " ", FormatValue(value), "\n");
}

}  // namespace

struct Registry::FamilyBase {
  std::string name, help;
  std::vector<std::string> label_names;
  MetricKind kind = MetricKind::kGauge;
  std::unique_ptr<Family<Counter>> counter;
  std::unique_ptr<Family<Gauge>> gauge;
  std::unique_ptr<Family<Histogram>> histogram;
  GaugeCallback callback;

  static std::unique_ptr<FamilyBase> Make(std::string name, std::string help,
                                          std::vector<std::string> label_names, MetricKind kind) {
    auto f = std::make_unique<FamilyBase>();
    f->name = std::move(name);
    f->help = std::move(help);
    f->label_names = std::move(label_names);
    f->kind = kind;
    return f;
  }

  void RenderTo(std::string* out, Counter& callback_errors) const {
    absl::StrAppend(out, "# HELP ", name, " ", EscapeHelp(help), "\n# TYPE ", name, " ",
                    KindName(kind), "\n");
    if (counter) {
      std::lock_guard<std::mutex> lock(counter->mu_);
      for (const auto& [values, c] : counter->children_) {
        absl::StrAppend(out, Line(name, LabelPairs(label_names, values), c->value()));
      }
    } else if (gauge) {
      std::lock_guard<std::mutex> lock(gauge->mu_);
      for (const auto& [values, g] : gauge->children_) {
        absl::StrAppend(out, Line(name, LabelPairs(label_names, values), g->value()));
      }
    } else if (histogram) {
      std::lock_guard<std::mutex> lock(histogram->mu_);
      for (const auto& [values, h] : histogram->children_) {
        const Histogram::Snapshot s = h->snapshot();
        const std::string pairs = LabelPairs(label_names, values);
        const std::string open = pairs.empty() ? "{" : pairs + ",";
        for (std::size_t i = 0; i < s.bounds.size(); ++i) {
          absl::StrAppend(out, name, "_bucket", open, "le=\"", FormatValue(s.bounds[i]), "\"} ",
                          s.counts[i], "\n");
        }
        absl::StrAppend(out, name, "_bucket", open, "le=\"+Inf\"} ", s.counts.back(), "\n");
        absl::StrAppend(out, Line(name + "_sum", pairs, s.sum));
        absl::StrAppend(out, name, "_count", pairs, pairs.empty() ? "" : "}", " ", s.counts.back(),
                        "\n");
      }
    } else if (callback) {
      std::vector<GaugeSample> samples = callback();
      std::sort(samples.begin(), samples.end(), [](const GaugeSample& a, const GaugeSample& b) {
        return a.label_values < b.label_values;
      });
      std::set<std::vector<std::string>> seen;
      for (const GaugeSample& s : samples) {
        // A wrong label count or a repeated series would make the exposition invalid.
        if (s.label_values.size() != label_names.size() || !seen.insert(s.label_values).second) {
          callback_errors.Inc();
          continue;
        }
        absl::StrAppend(out, Line(name, LabelPairs(label_names, s.label_values), s.value));
      }
    }
  }
};

template <typename T>
T& Family<T>::With(const std::vector<std::string>& label_values) {
  if (label_values.size() != owner_->label_names.size()) {
    std::fprintf(stderr, "metric %s: %zu label values for %zu labels\n", owner_->name.c_str(),
                 label_values.size(), owner_->label_names.size());
    std::abort();
  }
  std::lock_guard<std::mutex> lock(mu_);
  std::unique_ptr<T>& child = children_[label_values];
  if (child == nullptr) {
    if constexpr (std::is_same_v<T, Histogram>) {
      child = std::make_unique<Histogram>(bounds_);
    } else {
      child = std::make_unique<T>();
    }
  }
  return *child;
}

template class Family<Counter>;
template class Family<Gauge>;
template class Family<Histogram>;

namespace {

absl::Status CheckFamily(const std::string& name, const std::string& help,
                         const std::vector<std::string>& labels, bool histogram) {
  if (!IsMetricName(name)) {
    return absl::InvalidArgumentError(
        absl::StrCat("metric name '", name, "' is not [a-zA-Z_:][a-zA-Z0-9_:]*"));
  }
  if (help.empty()) return absl::InvalidArgumentError(absl::StrCat("metric ", name, ": no help"));
  std::set<std::string> seen;
  for (const std::string& l : labels) {
    if (!IsLabelName(l) || (histogram && l == "le")) {
      return absl::InvalidArgumentError(
          absl::StrCat("metric ", name, ": label name '", l, "' is not allowed"));
    }
    if (!seen.insert(l).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("metric ", name, ": label '", l, "' given twice"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

Registry::Registry() : callback_errors_(std::make_shared<Counter>()) {}
Registry::~Registry() = default;

absl::Status Registry::Insert(std::unique_ptr<FamilyBase> family) {
  std::lock_guard<std::mutex> lock(mu_);
  const std::string name = family->name;
  if (families_.contains(name) || name == "inkcell_metrics_callback_errors_total") {
    return absl::AlreadyExistsError(absl::StrCat("metric ", name, " is registered already"));
  }
  families_[name] = std::move(family);
  return absl::OkStatus();
}

absl::StatusOr<Family<Counter>*> Registry::AddCounter(std::string name, std::string help,
                                                      std::vector<std::string> label_names) {
  if (absl::Status s = CheckFamily(name, help, label_names, false); !s.ok()) return s;
  std::unique_ptr<FamilyBase> f = FamilyBase::Make(std::move(name), std::move(help),
                                                   std::move(label_names), MetricKind::kCounter);
  f->counter.reset(new Family<Counter>(f.get(), {}));
  Family<Counter>* out = f->counter.get();
  if (absl::Status s = Insert(std::move(f)); !s.ok()) return s;
  if (out->owner_->label_names.empty()) out->With({});  // shown as 0 before the first update
  return out;
}

absl::StatusOr<Family<Gauge>*> Registry::AddGauge(std::string name, std::string help,
                                                  std::vector<std::string> label_names) {
  if (absl::Status s = CheckFamily(name, help, label_names, false); !s.ok()) return s;
  std::unique_ptr<FamilyBase> f = FamilyBase::Make(std::move(name), std::move(help),
                                                   std::move(label_names), MetricKind::kGauge);
  f->gauge.reset(new Family<Gauge>(f.get(), {}));
  Family<Gauge>* out = f->gauge.get();
  if (absl::Status s = Insert(std::move(f)); !s.ok()) return s;
  if (out->owner_->label_names.empty()) out->With({});  // shown as 0 before the first update
  return out;
}

absl::StatusOr<Family<Histogram>*> Registry::AddHistogram(std::string name, std::string help,
                                                          std::vector<std::string> label_names,
                                                          std::vector<double> bounds) {
  if (absl::Status s = CheckFamily(name, help, label_names, true); !s.ok()) return s;
  if (bounds.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("metric ", name, ": no bucket bounds"));
  }
  for (std::size_t i = 0; i < bounds.size(); ++i) {
    if (!std::isfinite(bounds[i]) || (i > 0 && !(bounds[i] > bounds[i - 1]))) {
      return absl::InvalidArgumentError(
          absl::StrCat("metric ", name, ": bucket bounds must be finite and strictly increasing"));
    }
  }
  std::unique_ptr<FamilyBase> f = FamilyBase::Make(std::move(name), std::move(help),
                                                   std::move(label_names), MetricKind::kHistogram);
  f->histogram.reset(new Family<Histogram>(f.get(), std::move(bounds)));
  Family<Histogram>* out = f->histogram.get();
  if (absl::Status s = Insert(std::move(f)); !s.ok()) return s;
  if (out->owner_->label_names.empty()) out->With({});  // shown as 0 before the first update
  return out;
}

absl::Status Registry::AddGaugeCallback(std::string name, std::string help,
                                        std::vector<std::string> label_names,
                                        GaugeCallback callback) {
  if (absl::Status s = CheckFamily(name, help, label_names, false); !s.ok()) return s;
  if (!callback) return absl::InvalidArgumentError(absl::StrCat("metric ", name, ": no callback"));
  std::unique_ptr<FamilyBase> f = FamilyBase::Make(std::move(name), std::move(help),
                                                   std::move(label_names), MetricKind::kCallback);
  f->callback = std::move(callback);
  return Insert(std::move(f));
}

std::string Registry::Render() const {
  std::string out;
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& [name, family] : families_) family->RenderTo(&out, *callback_errors_);
  absl::StrAppend(&out,
                  "# HELP inkcell_metrics_callback_errors_total Samples a gauge callback returned "
                  "with a wrong label count or twice, dropped.\n"
                  "# TYPE inkcell_metrics_callback_errors_total counter\n",
                  Line("inkcell_metrics_callback_errors_total", "", callback_errors_->value()));
  return out;
}

}  // namespace inkcell::metrics
