// The registry's text exposition (format 0.0.4) byte for byte, its refusals, concurrent
// updates, and the HTTP endpoint scraped with an HTTP client.
#include "common/metrics/registry.h"

#include <cmath>
#include <limits>
#include <thread>
#include <vector>

#include "common/metrics/http_exporter.h"
#include "gtest/gtest.h"
#include "httplib.h"

namespace inkcell::metrics {
namespace {

constexpr char kCallbackErrorsTail[] =
    "# HELP inkcell_metrics_callback_errors_total Samples a gauge callback returned with a wrong "
    "label count or twice, dropped.\n"
    "# TYPE inkcell_metrics_callback_errors_total counter\n";

TEST(RegistryTest, RendersCounterGaugeAndHistogramExactly) {
  Registry r;
  auto calls = r.AddCounter("app_calls_total", "Calls.\nSecond line \\ backslash.", {"method"});
  ASSERT_TRUE(calls.ok()) << calls.status();
  (*calls)->With({"Get"}).Inc();
  (*calls)->With({"Get"}).Inc(2);
  (*calls)->With({"a\"b\\c\nd"}).Inc(0.5);
  auto temp = r.AddGauge("app_temperature_celsius", "Temperature.");
  ASSERT_TRUE(temp.ok());
  (*temp)->With({}).Set(-3.25);
  auto lat = r.AddHistogram("app_latency_seconds", "Latency.", {"code"}, {0.1, 0.5, 1});
  ASSERT_TRUE(lat.ok());
  Histogram& ok = (*lat)->With({"OK"});
  for (double v : {0.05, 0.1, 0.3, 2.0}) ok.Observe(v);
  ok.Observe(std::nan(""));  // ignored

  const std::string expected =
      "# HELP app_calls_total Calls.\\nSecond line \\\\ backslash.\n"
      "# TYPE app_calls_total counter\n"
      "app_calls_total{method=\"Get\"} 3\n"
      "app_calls_total{method=\"a\\\"b\\\\c\\nd\"} 0.5\n"
      "# HELP app_latency_seconds Latency.\n"
      "# TYPE app_latency_seconds histogram\n"
      "app_latency_seconds_bucket{code=\"OK\",le=\"0.1\"} 2\n"
      "app_latency_seconds_bucket{code=\"OK\",le=\"0.5\"} 3\n"
      "app_latency_seconds_bucket{code=\"OK\",le=\"1\"} 3\n"
      "app_latency_seconds_bucket{code=\"OK\",le=\"+Inf\"} 4\n"
      "app_latency_seconds_sum{code=\"OK\"} 2.45\n"
      "app_latency_seconds_count{code=\"OK\"} 4\n"
      "# HELP app_temperature_celsius Temperature.\n"
      "# TYPE app_temperature_celsius gauge\n"
      "app_temperature_celsius -3.25\n";
  EXPECT_EQ(r.Render(),
            expected + kCallbackErrorsTail + "inkcell_metrics_callback_errors_total 0\n");
}

TEST(RegistryTest, UnlabelledHistogramAndCallbackGauge) {
  Registry r;
  auto h = r.AddHistogram("x_seconds", "X.", {}, {1});
  ASSERT_TRUE(h.ok());
  (*h)->With({}).Observe(1);  // bounds are inclusive
  int depth = 7;
  ASSERT_TRUE(r.AddGaugeCallback("q_depth", "Depth.", {"queue"}, [&] {
                 return std::vector<GaugeSample>{{{"b"}, 1}, {{"a"}, double(depth)}, {{}, 9}};
               }).ok());
  const std::string text = r.Render();
  EXPECT_NE(text.find("x_seconds_bucket{le=\"1\"} 1\nx_seconds_bucket{le=\"+Inf\"} 1\n"
                      "x_seconds_sum 1\nx_seconds_count 1\n"),
            std::string::npos)
      << text;
  // Sorted by label values; the sample with no label value is dropped and counted.
  EXPECT_NE(text.find("q_depth{queue=\"a\"} 7\nq_depth{queue=\"b\"} 1\n"), std::string::npos)
      << text;
  EXPECT_NE(text.find("inkcell_metrics_callback_errors_total 1\n"), std::string::npos) << text;
}

TEST(RegistryTest, UnlabelledFamiliesShowZeroBeforeTheFirstUpdate) {
  Registry r;
  ASSERT_TRUE(r.AddCounter("c_total", "C.").ok());
  ASSERT_TRUE(r.AddHistogram("h", "H.", {}, {1}).ok());
  ASSERT_TRUE(r.AddCounter("l_total", "L.", {"x"}).ok());
  const std::string text = r.Render();
  EXPECT_NE(text.find("c_total 0\n"), std::string::npos) << text;
  EXPECT_NE(text.find("h_bucket{le=\"+Inf\"} 0\nh_sum 0\nh_count 0\n"), std::string::npos) << text;
  EXPECT_EQ(text.find("l_total{"), std::string::npos) << text;  // no label values yet
}

TEST(RegistryTest, Refusals) {
  Registry r;
  EXPECT_EQ(r.AddCounter("9bad", "h").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.AddCounter("bad-name", "h").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.AddCounter("ok", "").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.AddCounter("ok", "h", {"__x"}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.AddCounter("ok", "h", {"a", "a"}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.AddHistogram("h", "h", {"le"}, {1}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.AddHistogram("h", "h", {}, {1, 1}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(
      r.AddHistogram("h", "h", {}, {1, std::numeric_limits<double>::infinity()}).status().code(),
      absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.AddHistogram("h", "h", {}, {}).status().code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(r.AddCounter("ok:total", "h").ok());
  EXPECT_EQ(r.AddGauge("ok:total", "h").status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(r.AddGauge("inkcell_metrics_callback_errors_total", "h").status().code(),
            absl::StatusCode::kAlreadyExists);
}

TEST(RegistryTest, CounterNeverGoesDown) {
  Counter c;
  c.Inc(2);
  c.Inc(-1);
  c.Inc(std::numeric_limits<double>::infinity());
  c.Inc(std::nan(""));
  EXPECT_EQ(c.value(), 2);
}

TEST(RegistryTest, FormatsNumbers) {
  EXPECT_EQ(FormatValue(0.1), "0.1");
  EXPECT_EQ(FormatValue(1e-9), "1e-09");
  EXPECT_EQ(FormatValue(12345678901234.0), "12345678901234");
  EXPECT_EQ(FormatValue(std::numeric_limits<double>::infinity()), "+Inf");
  EXPECT_EQ(FormatValue(-std::numeric_limits<double>::infinity()), "-Inf");
  EXPECT_EQ(FormatValue(std::nan("")), "NaN");
}

TEST(RegistryTest, ConcurrentUpdatesAndScrapesLoseNothing) {
  Registry r;
  auto c = r.AddCounter("n_total", "N.", {"t"});
  auto h = r.AddHistogram("v", "V.", {}, {0.5});
  ASSERT_TRUE(c.ok() && h.ok());
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 10000; ++i) {
        (*c)->With({t % 2 ? "odd" : "even"}).Inc();
        (*h)->With({}).Observe(i % 2 ? 0.25 : 1.0);
        if (i % 1000 == 0) (void)r.Render();
      }
    });
  }
  for (auto& t : threads) t.join();
  const std::string text = r.Render();
  EXPECT_NE(text.find("n_total{t=\"even\"} 20000\nn_total{t=\"odd\"} 20000\n"), std::string::npos);
  EXPECT_NE(text.find("v_bucket{le=\"0.5\"} 20000\nv_bucket{le=\"+Inf\"} 40000\n"
                      "v_sum 25000\nv_count 40000\n"),
            std::string::npos)
      << text;
}

TEST(HttpExporterTest, ServesMetricsOnlyOnGetMetrics) {
  Registry r;
  auto c = r.AddCounter("scrapes_seen_total", "S.");
  ASSERT_TRUE(c.ok());
  (*c)->With({}).Inc(5);
  auto e = HttpExporter::Start(r, "127.0.0.1", 0);
  ASSERT_TRUE(e.ok()) << e.status();
  ASSERT_GT((*e)->port(), 0);
  EXPECT_EQ((*e)->address(), "127.0.0.1:" + std::to_string((*e)->port()));
  httplib::Client client("127.0.0.1", (*e)->port());
  auto res = client.Get("/metrics");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200);
  EXPECT_EQ(res->get_header_value("Content-Type"), "text/plain; version=0.0.4; charset=utf-8");
  EXPECT_EQ(res->body, r.Render());
  auto missing = client.Get("/other");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  auto post = client.Post("/metrics", "x", "text/plain");
  ASSERT_TRUE(post);
  EXPECT_EQ(post->status, 405);
  // The same port again cannot be bound.
  auto twice = HttpExporter::Start(r, "127.0.0.1", (*e)->port());
  EXPECT_EQ(twice.status().code(), absl::StatusCode::kUnavailable);
}

}  // namespace
}  // namespace inkcell::metrics
