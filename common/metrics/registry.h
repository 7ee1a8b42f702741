// A small Prometheus metrics registry: counters, gauges and histograms with fixed buckets, in
// labelled families, rendered in the text exposition format 0.0.4 (HELP and TYPE lines, label
// values escaped, histograms as _bucket{le=...} cumulative counts ending in le="+Inf", _sum and
// _count). Thread-safe: every update is lock-free or a short mutex, a scrape may run at any time.
// Families are registered once at start-up; gauges whose value lives elsewhere (a queue's depth,
// jobs per state in a database) are read through a callback at scrape time.
//
//   inkcell::metrics::Registry registry;
//   auto calls = registry.AddCounter("inkcell_calls_total", "Calls handled.", {"method", "code"});
//   (*calls)->With({"GetJob", "OK"}).Inc();
//   auto latency = registry.AddHistogram("inkcell_call_seconds", "Call latency, s.", {"method"},
//                                        inkcell::metrics::kLatencyBuckets);
//   (*latency)->With({"GetJob"}).Observe(0.004);
//   std::string text = registry.Render();   // what GET /metrics answers
//
// Units are in the names (Prometheus convention): seconds, ratios 0..1, radians.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::metrics {

/// Default latency buckets, s: 1 ms … 60 s.
inline const std::vector<double> kLatencyBuckets = {
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60};
/// Buckets for ratios 0..1 (coverage, overflow).
inline const std::vector<double> kRatioBuckets = {0.001, 0.005, 0.01, 0.02, 0.05, 0.1,  0.2,
                                                  0.5,   0.8,   0.9,  0.95, 0.98, 0.99, 1};

/// A value that only goes up (events, errors, seconds spent).
class Counter {
 public:
  /// Adds `v`; a negative or non-finite `v` is ignored (a counter never goes down).
  void Inc(double v = 1);
  double value() const { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<double> value_{0};
};

/// A value that goes up and down.
class Gauge {
 public:
  void Set(double v) { value_.store(v, std::memory_order_relaxed); }
  void Add(double v);
  double value() const { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<double> value_{0};
};

/// Observations counted into fixed buckets (upper bounds, inclusive), with their sum.
class Histogram {
 public:
  explicit Histogram(std::vector<double> bounds);
  /// A NaN observation is ignored.
  void Observe(double v);

  struct Snapshot {
    std::vector<double> bounds;         ///< finite upper bounds, increasing
    std::vector<std::uint64_t> counts;  ///< cumulative, one per bound, then +Inf (the total)
    double sum = 0;
  };
  Snapshot snapshot() const;

 private:
  const std::vector<double> bounds_;
  mutable std::mutex mu_;
  std::vector<std::uint64_t> counts_;  // per bucket, not cumulative; last is +Inf
  double sum_ = 0;
};

/// A metric with labels: one child per combination of label values, made on first use.
template <typename T>
class Family;

/// What a gauge callback returns: label values (in the family's label order) and a value.
struct GaugeSample {
  std::vector<std::string> label_values;
  double value = 0;
};
using GaugeCallback = std::function<std::vector<GaugeSample>()>;

class Registry {
 public:
  Registry();
  ~Registry();
  Registry(const Registry&) = delete;
  Registry& operator=(const Registry&) = delete;

  /// Registers a family. INVALID_ARGUMENT for a name that is not [a-zA-Z_:][a-zA-Z0-9_:]*, a
  /// label name that is not [a-zA-Z_][a-zA-Z0-9_]* (or starts with "__", or is "le" on a
  /// histogram), duplicate label names, empty help, or histogram bounds that are not finite and
  /// strictly increasing; ALREADY_EXISTS for a name registered before. The family lives as long
  /// as the registry. A family without labels has its one child from the start (rendered as 0).
  absl::StatusOr<Family<Counter>*> AddCounter(std::string name, std::string help,
                                              std::vector<std::string> label_names = {});
  absl::StatusOr<Family<Gauge>*> AddGauge(std::string name, std::string help,
                                          std::vector<std::string> label_names = {});
  absl::StatusOr<Family<Histogram>*> AddHistogram(std::string name, std::string help,
                                                  std::vector<std::string> label_names,
                                                  std::vector<double> bounds);
  /// A gauge family whose samples `callback` returns at every scrape (it runs on the scraping
  /// thread and must be quick and thread-safe). Samples whose label count is wrong are
  /// dropped and counted in inkcell_metrics_callback_errors_total.
  absl::Status AddGaugeCallback(std::string name, std::string help,
                                std::vector<std::string> label_names, GaugeCallback callback);

  /// Every family in the text exposition format 0.0.4, sorted by name, children by label values.
  std::string Render() const;

  struct FamilyBase;  // the family types' common part (registry.cc)

 private:
  absl::Status Insert(std::unique_ptr<FamilyBase> family);

  mutable std::mutex mu_;
  std::map<std::string, std::unique_ptr<FamilyBase>> families_;
  std::shared_ptr<Counter> callback_errors_;
};

template <typename T>
class Family {
 public:
  /// The child for `label_values` (one per label name, in order). A wrong count is a programming
  /// error: it aborts naming the family.
  T& With(const std::vector<std::string>& label_values);

 private:
  friend class Registry;
  friend struct Registry::FamilyBase;
  Family(const Registry::FamilyBase* owner, std::vector<double> bounds)
      : owner_(owner), bounds_(std::move(bounds)) {}

  const Registry::FamilyBase* owner_;
  std::vector<double> bounds_;  // histograms only
  mutable std::mutex mu_;
  std::map<std::vector<std::string>, std::unique_ptr<T>> children_;
};

/// Escaping of the text format: label values escape the backslash, the double quote and the
/// line feed; HELP text the backslash and the line feed. Numbers: shortest round-trip form, "+Inf",
/// "-Inf", "NaN".
std::string EscapeLabelValue(absl::string_view v);
std::string EscapeHelp(absl::string_view v);
std::string FormatValue(double v);

}  // namespace inkcell::metrics
