// The inspection service over real gRPC on loopback (port 0): a rendered pair by path and by
// inline bytes, the overlay file, and every documented error code.
#include "services/inspection/server/inspection_service.h"

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include "common/file_util.h"
#include "common/rpc/client.h"
#include "common/rpc/server.h"
#include "common/rpc/transform_proto.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/inspection.grpc.pb.h"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"
#include "sim/render/renderer.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

class InspectionServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ =
        new fs::path(fs::temp_directory_path() / ("inkcell_inspsvc_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_ / "root");
    const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
    render::PairOptions o;
    o.after_shift_x_px = 6;
    auto pair = render::RenderPair(ball, render::PathFromCircles(ball), o);
    ASSERT_TRUE(pair.ok()) << pair.status();
    ASSERT_TRUE(inspection::WritePhoto(Path("before.png"), pair->before).ok());
    ASSERT_TRUE(inspection::WritePhoto(Path("after.png"), pair->after).ok());
    // The ball's grooves and the before camera, as a cell gives them from its scan and its
    // calibration.
    std::ofstream(Path("grooves.json")) << inspection::GrooveModelJson(render::GrooveModelOf(ball));
    std::ofstream(Path("camera.json"))
        << inspection::CameraModelJson(render::CameraModelOf(pair->before_camera));
    std::ofstream(Path("bad-grooves.json")) << "{\"radius_mm\": 110}";
    // An "after" image that is not the same scene: seeded noise of the same size.
    inspection::Photo noise = pair->after;
    std::mt19937 rng(7);
    for (std::uint8_t& v : noise.data) v = static_cast<std::uint8_t>(rng());
    ASSERT_TRUE(inspection::WritePhoto(Path("unrelated.png"), noise).ok());
    // Beside the root, not beneath it: a valid image and a file no response may quote.
    ASSERT_TRUE(inspection::WritePhoto(Outside("outside.png"), pair->after).ok());
    std::ofstream(Outside("secret.txt")) << "root:x:0:0:SECRET-LINE\n";
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  // Beneath the service's file root.
  static std::string Path(const std::string& name) { return (*dir_ / "root" / name).string(); }
  static std::string Outside(const std::string& name) { return (*dir_ / name).string(); }

  void SetUp() override {
    rpc::ServerOptions o;
    o.listen = "127.0.0.1:0";
    // One worker and one waiting slot: sequential calls always get in (a finished call's task
    // may still be winding down when the next one arrives); four at once cannot.
    o.pool.threads = 1;
    o.pool.queue_capacity = 1;
    auto server = rpc::Server::Create(o, "inkcell-inspectd-test");
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    inspection_server::InspectionServiceOptions options;
    options.file_root = (*dir_ / "root").string();
    server_->AddService(inspection_server::MakeInspectionService(options, &server_->pool()),
                        inspection_server::kInspectionServiceName,
                        inspection_server::InspectionServiceRoles());
    ASSERT_TRUE(server_->Start().ok());
    channel_ = grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials());
    stub_ = v1::InspectionService::NewStub(channel_);
  }

  grpc::Status Call(const v1::InspectRequest& req, v1::InspectionReport* rep) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    return stub_->Inspect(&ctx, req, rep);
  }

  static v1::InspectRequest ByPath() {
    v1::InspectRequest r;
    r.mutable_before()->set_path(Path("before.png"));
    r.mutable_after()->set_path(Path("after.png"));
    r.set_recipe("size7");
    return r;
  }

  static fs::path* dir_;
  std::unique_ptr<rpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::InspectionService::Stub> stub_;
};
fs::path* InspectionServiceTest::dir_ = nullptr;

TEST_F(InspectionServiceTest, ReportsWhatTheStageComputesAndWritesTheOverlay) {
  EXPECT_TRUE(*rpc::CheckHealth(channel_, inspection_server::kInspectionServiceName, 2.0));
  v1::InspectRequest req = ByPath();
  req.set_overlay_png_path(Path("overlay.png"));
  v1::InspectionReport rep;
  const grpc::Status s = Call(req, &rep);
  ASSERT_TRUE(s.ok()) << s.error_message();
  // The service adds nothing of its own: the numbers are the stage's on the same files.
  auto before = inspection::ReadPhoto(Path("before.png"));
  auto after = inspection::ReadPhoto(Path("after.png"));
  auto direct = inspection::Inspect(*before, *after,
                                    inspection::InspectionOptions::ForRecipe(*LoadRecipe("size7")));
  ASSERT_TRUE(direct.ok()) << direct.status();
  EXPECT_DOUBLE_EQ(rep.coverage(), direct->metrics.all.coverage);
  EXPECT_DOUBLE_EQ(rep.overflow_of_ink(), direct->metrics.all.overflow_of_ink);
  EXPECT_DOUBLE_EQ(rep.overflow_of_groove(), direct->metrics.all.overflow_of_groove);
  EXPECT_EQ(rep.pass(), direct->metrics.pass);
  EXPECT_GT(rep.coverage(), 0.8);  // a perfect path on a slightly moved camera
  EXPECT_TRUE(rep.registration().ok());
  EXPECT_EQ(rep.registration().homography().m_size(), 9);
  EXPECT_EQ(rep.overlay_png_path(), Path("overlay.png"));
  EXPECT_TRUE(inspection::ReadPhoto(Path("overlay.png")).ok());
  // Inline bytes give the same answer.
  v1::InspectRequest inline_req;
  inline_req.set_recipe("size7");
  inline_req.mutable_before()->set_data(*inspection::EncodePhoto(*before, "png"));
  inline_req.mutable_after()->set_data(*inspection::EncodePhoto(*after, "png"));
  v1::InspectionReport rep2;
  ASSERT_TRUE(Call(inline_req, &rep2).ok());
  EXPECT_DOUBLE_EQ(rep2.coverage(), rep.coverage());
}

TEST_F(InspectionServiceTest, ErrorsNameTheField) {
  struct Case {
    const char* name;
    v1::InspectRequest req;
    grpc::StatusCode code;
    const char* field;
  };
  std::vector<Case> cases;
  {
    v1::InspectRequest r = ByPath();
    r.clear_before();
    cases.push_back({"no before", r, grpc::StatusCode::INVALID_ARGUMENT, "before"});
  }
  {
    v1::InspectRequest r = ByPath();
    r.mutable_after()->set_path(Path("missing.png"));
    cases.push_back({"missing file", r, grpc::StatusCode::NOT_FOUND, "after.path"});
  }
  {
    v1::InspectRequest r = ByPath();
    r.mutable_after()->set_data("\x89PNG\r\n\x1a\n garbage");
    cases.push_back({"corrupt data", r, grpc::StatusCode::INVALID_ARGUMENT, "after.data"});
  }
  {
    v1::InspectRequest r = ByPath();
    r.set_recipe("size9");
    cases.push_back({"unknown recipe", r, grpc::StatusCode::INVALID_ARGUMENT, "recipe"});
  }
  {
    v1::InspectRequest r = ByPath();
    r.mutable_after()->set_path(Path("unrelated.png"));
    // Noise as the after image: refused with a code (the ball it finds there is not the before
    // image's ball, or none is found), never scored.
    cases.push_back({"unrelated images", r, grpc::StatusCode::FAILED_PRECONDITION, "refused ("});
  }
  for (const Case& c : cases) {
    v1::InspectionReport rep;
    const grpc::Status s = Call(c.req, &rep);
    EXPECT_EQ(s.error_code(), c.code) << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.field), std::string::npos)
        << c.name << ": " << s.error_message();
  }
  // Over the 2 MiB receive limit.
  v1::InspectRequest big = ByPath();
  big.mutable_after()->set_data(std::string(3 << 20, 'x'));
  v1::InspectionReport rep;
  EXPECT_EQ(Call(big, &rep).error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  // A deadline that has passed.
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() - std::chrono::milliseconds(1));
  EXPECT_EQ(stub_->Inspect(&ctx, ByPath(), &rep).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
}

// The scan's grooves and the camera by path: the stage's numbers on the projected band, the
// fit's correction among the metrics; both or neither; a malformed model names its field.
TEST_F(InspectionServiceTest, TheScansGroovesAndTheCameraByPath) {
  v1::InspectRequest req = ByPath();
  req.set_groove_model_path(Path("grooves.json"));
  req.set_camera_model_path(Path("camera.json"));
  v1::InspectionReport rep;
  const grpc::Status s = Call(req, &rep);
  ASSERT_TRUE(s.ok()) << s.error_message();
  inspection::InspectionOptions o = inspection::InspectionOptions::ForRecipe(*LoadRecipe("size7"));
  o.groove_model = *inspection::ReadGrooveModel(Path("grooves.json"));
  o.camera = *inspection::ReadCameraModel(Path("camera.json"));
  auto direct = inspection::Inspect(*inspection::ReadPhoto(Path("before.png")),
                                    *inspection::ReadPhoto(Path("after.png")), o);
  ASSERT_TRUE(direct.ok()) << direct.status();
  EXPECT_DOUBLE_EQ(rep.coverage(), direct->metrics.all.coverage);
  double samples = 0, rotation = -1;
  for (const v1::Metric& m : rep.metrics()) {
    if (m.name() == "groove_model_samples") samples = m.value();
    if (m.name() == "groove_model_rotation_deg") rotation = m.value();
  }
  EXPECT_GT(samples, 200);
  EXPECT_GE(rotation, 0);
  EXPECT_LT(rotation, 0.2);  // the camera file is the renderer's own
  req.clear_camera_model_path();
  EXPECT_EQ(Call(req, &rep).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  req.set_camera_model_path(Path("camera.json"));
  req.set_groove_model_path(Path("bad-grooves.json"));
  const grpc::Status bad = Call(req, &rep);
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(bad.error_message().find("groove_model_path"), std::string::npos)
      << bad.error_message();
  EXPECT_NE(bad.error_message().find("groove_width_mm"), std::string::npos) << bad.error_message();
}

double MetricOf(const v1::InspectionReport& rep, const std::string& name, double absent = -1) {
  for (const v1::Metric& m : rep.metrics()) {
    if (m.name() == name) return m.value();
  }
  return absent;
}

// The cell's way: the groove model inline and the ball's pose in W; the service's own camera
// calibration places the camera. The same numbers as the model files by path; without a
// calibration the pair is judged from the images alone and the report says so.
TEST_F(InspectionServiceTest, TheScansGroovesInlineThroughTheServicesCalibration) {
  const inspection::CameraModel cam = *inspection::ReadCameraModel(Path("camera.json"));
  const Eigen::Isometry3d T_W_B = Eigen::Translation3d(520, 0, 130) *
                                  Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 0.5, 1).normalized());
  const inspection::CameraCalibration cal{.width = 640,
                                          .height = 480,
                                          .fx = cam.fx,
                                          .fy = cam.fy,
                                          .cx = cam.cx,
                                          .cy = cam.cy,
                                          .T_W_C = T_W_B * cam.T_C_B.inverse()};
  v1::InspectRequest req = ByPath();
  req.set_groove_model_json(*ReadFileToString(Path("grooves.json")));
  rpc::TransformToProto(T_W_B, req.mutable_t_w_b());
  inspection_server::InspectionServiceOptions o;
  o.file_root = (*dir_ / "root").string();

  absl::StatusOr<v1::InspectionReport> plain = inspection_server::RunInspect(req, o);
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ(MetricOf(*plain, "groove_model_used"), 0);
  EXPECT_EQ(MetricOf(*plain, "groove_model_samples"), -1);  // no fit ran

  o.camera_calibration = cal;
  absl::StatusOr<v1::InspectionReport> used = inspection_server::RunInspect(req, o);
  ASSERT_TRUE(used.ok()) << used.status();
  EXPECT_EQ(MetricOf(*used, "groove_model_used"), 1);
  EXPECT_GT(MetricOf(*used, "groove_model_samples"), 200);
  EXPECT_LT(MetricOf(*used, "groove_model_rotation_deg"), 0.2);
  v1::InspectRequest by_path = ByPath();
  by_path.set_groove_model_path(Path("grooves.json"));
  by_path.set_camera_model_path(Path("camera.json"));
  absl::StatusOr<v1::InspectionReport> files = inspection_server::RunInspect(by_path, o);
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_NEAR(used->coverage(), files->coverage(), 1e-9);
  EXPECT_NEAR(used->overflow_of_ink(), files->overflow_of_ink(), 1e-9);
  EXPECT_NE(used->coverage(), plain->coverage());  // the band, not the image's mask

  // What is refused, and how.
  auto expect = [&](const v1::InspectRequest& r,
                    const inspection_server::InspectionServiceOptions& opt, absl::StatusCode code,
                    const std::string& text) {
    absl::StatusOr<v1::InspectionReport> rep = inspection_server::RunInspect(r, opt);
    ASSERT_FALSE(rep.ok()) << text;
    EXPECT_EQ(rep.status().code(), code) << rep.status();
    EXPECT_NE(rep.status().message().find(text), std::string::npos) << rep.status();
  };
  v1::InspectRequest r = req;
  r.clear_t_w_b();
  expect(r, o, absl::StatusCode::kInvalidArgument, "go together");
  r = req;
  r.set_groove_model_path(Path("grooves.json"));
  r.set_camera_model_path(Path("camera.json"));
  expect(r, o, absl::StatusCode::kInvalidArgument, "not both");
  r = req;
  r.set_groove_model_json("{\"radius_mm\": 110}");
  expect(r, o, absl::StatusCode::kInvalidArgument, "groove_model_json");
  r = req;
  r.mutable_t_w_b()->mutable_m()->RemoveLast();
  expect(r, o, absl::StatusCode::kInvalidArgument, "t_w_b: 15 numbers");
  r = req;
  r.mutable_t_w_b()->set_m(0, 2.0);  // a scaled axis: no rotation
  expect(r, o, absl::StatusCode::kInvalidArgument, "t_w_b: not a rigid transform");
  r = req;
  rpc::TransformToProto(cal.T_W_C * Eigen::Translation3d(0, 0, -500), r.mutable_t_w_b());
  expect(r, o, absl::StatusCode::kInvalidArgument, "not in front of the camera");
  inspection_server::InspectionServiceOptions other = o;
  other.camera_calibration->width = 1296;
  other.camera_calibration->height = 972;
  expect(req, other, absl::StatusCode::kFailedPrecondition, "the camera calibration's 1296 x 972");
}

TEST_F(InspectionServiceTest, PathsAreOpenedBeneathTheFileRootOnly) {
  // Each probe is refused with INVALID_ARGUMENT naming the field, at once (a FIFO is never
  // waited on), quoting nothing of a file outside the root; the service stays up.
  ASSERT_EQ(::mkfifo(Path("pipe.png").c_str(), 0600), 0);
  ASSERT_EQ(::mkfifo(Path("pipe.json").c_str(), 0600), 0);
  fs::create_symlink(Outside("outside.png"), Path("link-out.png"));
  fs::create_symlink("loop-b.png", Path("loop-a.png"));
  fs::create_symlink("loop-a.png", Path("loop-b.png"));
  struct Case {
    const char* name;
    std::function<void(v1::InspectRequest&)> edit;
    const char* field;
  };
  const std::string long_component(300, 'n');
  const std::vector<Case> cases = {
      {"absolute outside", [](auto& r) { r.mutable_after()->set_path(Outside("outside.png")); },
       "after.path"},
      {"dot-dot", [](auto& r) { r.mutable_after()->set_path("../outside.png"); }, "after.path"},
      {"symlink out", [](auto& r) { r.mutable_before()->set_path(Path("link-out.png")); },
       "before.path"},
      {"symlink loop", [](auto& r) { r.mutable_before()->set_path(Path("loop-a.png")); },
       "before.path"},
      {"300-character component",
       [&](auto& r) { r.mutable_before()->set_path(Path(long_component + "/x.png")); },
       "before.path"},
      {"FIFO image", [](auto& r) { r.mutable_after()->set_path(Path("pipe.png")); }, "after.path"},
      {"device", [](auto& r) { r.mutable_after()->set_path("/dev/zero"); }, "after.path"},
      {"FIFO recipe", [](auto& r) { r.set_recipe(Path("pipe.json")); }, "recipe"},
      {"recipe outside", [](auto& r) { r.set_recipe(Outside("secret.txt")); }, "recipe"},
      {"recipe /etc/passwd", [](auto& r) { r.set_recipe("/etc/passwd"); }, "recipe"},
      {"overlay outside", [](auto& r) { r.set_overlay_png_path(Outside("overlay.png")); },
       "overlay_png_path"},
      {"overlay dot-dot", [](auto& r) { r.set_overlay_png_path("../secret.txt"); },
       "overlay_png_path"},
      {"groove model outside",
       [](auto& r) {
         r.set_groove_model_path(Outside("secret.txt"));
         r.set_camera_model_path(Path("camera.json"));
       },
       "groove_model_path"},
      {"camera model FIFO",
       [](auto& r) {
         r.set_groove_model_path(Path("grooves.json"));
         r.set_camera_model_path(Path("pipe.json"));
       },
       "camera_model_path"},
  };
  for (const Case& c : cases) {
    v1::InspectRequest r = ByPath();
    c.edit(r);
    v1::InspectionReport rep;
    const grpc::Status s = Call(r, &rep);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
        << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.field), std::string::npos) << c.name;
    EXPECT_EQ(s.error_message().find("SECRET"), std::string::npos) << c.name;
    EXPECT_EQ(s.error_message().find("root:x"), std::string::npos) << c.name;
    EXPECT_LT(s.error_message().size(), 600u) << c.name;
  }
  EXPECT_FALSE(fs::exists(Outside("overlay.png")));
  // An overlay name that is a symlink to a file outside is replaced, not written through.
  fs::create_symlink(Outside("secret.txt"), Path("overlay-link.png"));
  v1::InspectRequest r = ByPath();
  r.set_overlay_png_path(Path("overlay-link.png"));
  v1::InspectionReport rep;
  ASSERT_TRUE(Call(r, &rep).ok());
  std::ifstream secret(Outside("secret.txt"));
  std::string line;
  std::getline(secret, line);
  EXPECT_EQ(line, "root:x:0:0:SECRET-LINE");
  EXPECT_FALSE(fs::is_symlink(Path("overlay-link.png")));
  EXPECT_TRUE(inspection::ReadPhoto(Path("overlay-link.png")).ok());
  EXPECT_TRUE(*rpc::CheckHealth(channel_, inspection_server::kInspectionServiceName, 2.0));
}

TEST(InspectionServiceOptionsTest, TheDefaultFileRootIsADirectoryOfItsOwn) {
  const inspection_server::InspectionServiceOptions o;
  EXPECT_EQ(o.EffectiveFileRoot(), inspection_server::kDefaultFileRoot);
  EXPECT_FALSE(o.EffectiveFileRoot().empty());
}

TEST_F(InspectionServiceTest, FullPoolSaysResourceExhausted) {
  // One worker, one waiting slot: of four simultaneous calls at least one is refused at once.
  std::vector<std::thread> threads;
  std::atomic<int> exhausted{0}, ok{0};
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([&] {
      v1::InspectionReport rep;
      const grpc::Status s = Call(ByPath(), &rep);
      if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) ++exhausted;
      if (s.ok()) ++ok;
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_GE(ok.load(), 1);
  EXPECT_GE(exhausted.load(), 1);
  EXPECT_EQ(ok.load() + exhausted.load(), 4);
}

}  // namespace
}  // namespace inkcell
