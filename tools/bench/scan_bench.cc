// Scan-stage benchmark: inkcell's scan stage against the same steps done with stock PCL classes
// (VoxelGrid, StatisticalOutlierRemoval k = 50, SACSegmentation sphere RANSAC with radius limits,
// EuclideanClusterExtraction) on one ≈500 k-point scan, in one run, single-threaded.
//
//   inkcell-bench-scan [--input scan.ply | --seed N] [--repeat 5]
//
// Prints time per step (median over the repeats), the ratio, peak memory after our stage and
// after PCL's, and the centre error of both against the simulator's ground truth.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>

#include "absl/flags/flag.h"
#include "common/allocator_tuning.h"
#include "common/cloud_io.h"
#include "common/command_line.h"
#include "common/resource_usage.h"
#include "common/stopwatch.h"
#include "pcl/ModelCoefficients.h"
#include "pcl/filters/statistical_outlier_removal.h"
#include "pcl/filters/voxel_grid.h"
#include "pcl/point_types.h"
#include "pcl/search/kdtree.h"
#include "pcl/segmentation/extract_clusters.h"
#include "pcl/segmentation/sac_segmentation.h"
#include "services/scan/core/scan_stage.h"
#include "sim/scan/scan_simulator.h"

namespace {

using inkcell::Clock;
using inkcell::MillisecondsBetween;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct PclTimes {
  double voxel = 0, sor = 0, sphere = 0, groove = 0, total = 0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0;
  std::size_t groove_points = 0;
};

PclTimes RunPcl(const inkcell::PointCloud& in, double rmin, double rmax) {
  PclTimes t;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    (*cloud)[i] = pcl::PointXYZ(in.points[i].x(), in.points[i].y(), in.points[i].z());
  }
  const auto t0 = Clock::now();
  pcl::PointCloud<pcl::PointXYZ>::Ptr down(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::VoxelGrid<pcl::PointXYZ> vg;
  vg.setInputCloud(cloud);
  vg.setLeafSize(1.5f, 1.5f, 1.5f);
  vg.filter(*down);
  const auto t1 = Clock::now();
  pcl::PointCloud<pcl::PointXYZ>::Ptr clean(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
  sor.setInputCloud(down);
  sor.setMeanK(50);
  sor.setStddevMulThresh(1.0);
  sor.filter(*clean);
  const auto t2 = Clock::now();
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setOptimizeCoefficients(true);
  seg.setModelType(pcl::SACMODEL_SPHERE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(1.5);
  seg.setRadiusLimits(rmin, rmax);
  seg.setMaxIterations(1000);
  seg.setInputCloud(clean);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coeffs;
  seg.segment(inliers, coeffs);
  const auto t3 = Clock::now();
  if (coeffs.values.size() == 4) {
    t.center = Eigen::Vector3d(coeffs.values[0], coeffs.values[1], coeffs.values[2]);
    t.radius = coeffs.values[3];
  }
  pcl::PointCloud<pcl::PointXYZ>::Ptr groove(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : *clean) {
    const Eigen::Vector3d d = Eigen::Vector3d(p.x, p.y, p.z) - t.center;
    const double r = d.norm();
    if (r < t.radius - 0.5 && r > t.radius - 6.0) {
      groove->push_back(pcl::PointXYZ(d.x(), d.y(), d.z()));
    }
  }
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  tree->setInputCloud(groove);
  std::vector<pcl::PointIndices> clusters;
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(3.0);
  ec.setMinClusterSize(30);
  ec.setMaxClusterSize(100000000);
  ec.setSearchMethod(tree);
  ec.setInputCloud(groove);
  ec.extract(clusters);
  const auto t4 = Clock::now();
  for (const auto& c : clusters) t.groove_points += c.indices.size();
  t.voxel = MillisecondsBetween(t0, t1);
  t.sor = MillisecondsBetween(t1, t2);
  t.sphere = MillisecondsBetween(t2, t3);
  t.groove = MillisecondsBetween(t3, t4);
  t.total = MillisecondsBetween(t0, t4);
  return t;
}

}  // namespace

ABSL_FLAG(std::string, input, "", "scan file to use instead of a simulated one");
ABSL_FLAG(std::uint64_t, seed, 1, "simulator seed (when no --input)");
ABSL_FLAG(std::uint64_t, points, 500000, "simulated point count");
ABSL_FLAG(std::uint32_t, logos, 1, "simulated logo holes");
ABSL_FLAG(std::uint32_t, repeat, 5, "runs of each pipeline; the median is printed");

int main(int argc, char** argv) {
  inkcell::KeepFreedMemoryInProcess();  // for both pipelines alike
  inkcell::CommandLine command_line(
      "inkcell-bench-scan",
      "usage: inkcell-bench-scan [--input FILE | --seed N] [--repeat N]\n\n"
      "Times inkcell's scan stage and the stock-PCL steps on the same scan (single thread).\n\n"
      "example:\n  taskset -c 1 inkcell-bench-scan --repeat 5\n");
  command_line.TakeFlagsDefinedIn(__FILE__);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::string input = absl::GetFlag(FLAGS_input);
  const std::uint64_t seed = absl::GetFlag(FLAGS_seed), points = absl::GetFlag(FLAGS_points);
  const std::uint32_t logos = absl::GetFlag(FLAGS_logos);
  const std::int64_t repeat = std::max<std::uint32_t>(absl::GetFlag(FLAGS_repeat), 1);

  inkcell::PointCloud cloud;
  std::optional<inkcell::sim::ScanTruth> truth;
  if (!input.empty()) {
    auto c = inkcell::ReadPointCloud(input, {});
    if (!c.ok()) {
      std::cerr << c.status().message() << "\n";
      return 1;
    }
    cloud = *std::move(c);
  } else {
    inkcell::sim::ScanSimOptions o;
    o.seed = seed;
    o.points = static_cast<std::size_t>(points);
    o.logos = static_cast<int>(logos);
    o.noise_sigma_mm = 0.05;
    o.outlier_fraction = 0.01;
    auto s = inkcell::sim::SimulateScan(o);
    if (!s.ok()) {
      std::cerr << s.status().message() << "\n";
      return 1;
    }
    cloud = std::move(s->cloud);
    truth = s->truth;
  }
  const double mem_input = inkcell::PeakRssMb();
  inkcell::scan::ScanOptions options =
      inkcell::scan::ScanOptions::ForRecipe(*inkcell::BuiltinRecipe("size5"));
  std::vector<double> ours_units, ours_total, ours_voxel, ours_sor, ours_sphere, ours_groove,
      ours_frame;
  inkcell::scan::ScanResult last;
  // One warm-up run of each pipeline first: on some VMs the first touch of fresh memory costs
  // ~3 µs a page, which would otherwise dominate whichever pipeline runs first.
  const double first_ms = [&] {
    auto r = inkcell::scan::RunScanStage(cloud, options);
    return r.ok() ? r->timings.total_ms : -1.0;
  }();
  const double mem_first = inkcell::PeakRssMb();
  for (int i = 0; i < repeat; ++i) {
    auto r = inkcell::scan::RunScanStage(cloud, options);
    if (!r.ok()) {
      std::cerr << "inkcell scan stage failed: " << r.status().message() << "\n";
      return 1;
    }
    ours_units.push_back(r->timings.units_ms);
    ours_total.push_back(r->timings.total_ms);
    ours_voxel.push_back(r->timings.voxel_ms);
    ours_sor.push_back(r->timings.outliers_ms);
    ours_sphere.push_back(r->timings.sphere_ms);
    ours_groove.push_back(r->timings.groove_ms);
    ours_frame.push_back(r->timings.frame_ms);
    last = *std::move(r);
  }
  const double mem_ours = inkcell::PeakRssMb();
  const double pcl_first_ms =
      RunPcl(cloud, options.sphere.radius_min_mm, options.sphere.radius_max_mm).total;
  std::vector<PclTimes> pcl;
  for (int i = 0; i < repeat; ++i) {
    pcl.push_back(RunPcl(cloud, options.sphere.radius_min_mm, options.sphere.radius_max_mm));
  }
  const double mem_pcl = inkcell::PeakRssMb();
  auto med = [&](double PclTimes::*f) {
    std::vector<double> v;
    for (const auto& p : pcl) v.push_back(p.*f);
    return Median(v);
  };
  std::printf("scan benchmark: %zu points, median of %lld runs, single thread\n", cloud.size(),
              static_cast<long long>(repeat));
  std::printf("%-28s %12s %12s\n", "step", "inkcell ms", "stock PCL ms");
  std::printf("%-28s %12.2f %12s\n", "validate + units", Median(ours_units), "-");
  std::printf("%-28s %12.2f %12.2f\n", "voxel grid 1.5 mm", Median(ours_voxel),
              med(&PclTimes::voxel));
  std::printf("%-28s %12.2f %12.2f\n", "outlier removal", Median(ours_sor), med(&PclTimes::sor));
  std::printf("%-28s %12.2f %12.2f\n", "sphere fit", Median(ours_sphere), med(&PclTimes::sphere));
  std::printf("%-28s %12.2f %12.2f\n", "groove points + clusters", Median(ours_groove),
              med(&PclTimes::groove));
  std::printf("%-28s %12.2f %12s\n", "ball frame (rings + PCA)", Median(ours_frame), "-");
  std::printf("%-28s %12.2f %12.2f\n", "total", Median(ours_total), med(&PclTimes::total));
  std::printf("speed-up (PCL steps / whole inkcell stage): %.1fx\n",
              med(&PclTimes::total) / Median(ours_total));
  std::printf("first (cold) run: inkcell %.2f ms, stock PCL %.2f ms\n", first_ms, pcl_first_ms);
  std::printf(
      "peak RSS: input %.1f MB, after one inkcell run %.1f MB (+%.1f MB), after all "
      "inkcell runs %.1f MB, after PCL %.1f MB\n",
      mem_input, mem_first, mem_first - mem_input, mem_ours, mem_pcl);
  if (truth) {
    const double e_ours = (last.sphere.center - truth->center_mm).norm();
    const double e_pcl = (pcl.back().center - truth->center_mm).norm();
    std::printf("centre error vs truth: inkcell %.4f mm, stock PCL %.4f mm\n", e_ours, e_pcl);
    std::printf("radius error vs truth: inkcell %.4f mm, stock PCL %.4f mm\n",
                last.sphere.radius_mm - truth->radius_mm, pcl.back().radius - truth->radius_mm);
    std::printf("groove points: inkcell %zu, stock PCL %zu\n", last.groove_B.size(),
                pcl.back().groove_points);
  }
  return 0;
}
