// The inspection service over real gRPC on loopback (port 0): a rendered pair by path and by
// inline bytes, the overlay file, and every documented error code.
#include "services/inspection/server/inspection_service.h"

#include <unistd.h>

#include <filesystem>
#include <random>

#include "common/rpc/client.h"
#include "common/rpc/server.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/inspection.grpc.pb.h"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"
#include "tools/render/renderer.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

class InspectionServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ =
        new fs::path(fs::temp_directory_path() / ("inkcell_inspsvc_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
    render::PairOptions o;
    o.after_shift_x_px = 6;
    auto pair = render::RenderPair(ball, render::PathFromCircles(ball), o);
    ASSERT_TRUE(pair.ok()) << pair.status();
    ASSERT_TRUE(inspection::WritePhoto(Path("before.png"), pair->before).ok());
    ASSERT_TRUE(inspection::WritePhoto(Path("after.png"), pair->after).ok());
    // An "after" image that is not the same scene: seeded noise of the same size.
    inspection::Photo noise = pair->after;
    std::mt19937 rng(7);
    for (std::uint8_t& v : noise.data) v = static_cast<std::uint8_t>(rng());
    ASSERT_TRUE(inspection::WritePhoto(Path("unrelated.png"), noise).ok());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string Path(const std::string& name) { return (*dir_ / name).string(); }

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
    server_->AddService(inspection_server::MakeInspectionService({}, &server_->pool()),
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
    cases.push_back({"unrelated images", r, grpc::StatusCode::FAILED_PRECONDITION, "regist"});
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
