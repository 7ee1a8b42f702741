#include "tests/service_test_util.h"

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <future>

#include "absl/strings/str_cat.h"
#include "common/sha256.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/generic/generic_stub.h"
#include "grpcpp/security/credentials.h"
#include "gtest/gtest.h"
#include "services/planning/server/planning_service.h"
#include "services/scan/server/scan_service.h"

namespace inkcell::testing {

std::string MakeTempDir(const std::string& prefix) {
  std::string templ = absl::StrCat(::testing::TempDir(), "/", prefix, "-XXXXXX");
  char* d = ::mkdtemp(templ.data());
  EXPECT_NE(d, nullptr);
  return templ;
}

namespace {
const sim::SimulatedScan* Simulate(std::size_t points) {
  sim::ScanSimOptions o;
  o.seed = 11;
  o.points = points;
  absl::StatusOr<sim::SimulatedScan> s = sim::SimulateScan(o);
  EXPECT_TRUE(s.ok()) << s.status();
  return new sim::SimulatedScan(*std::move(s));
}
}  // namespace

const sim::SimulatedScan& SmallScan() {
  static const sim::SimulatedScan* scan = Simulate(100'000);
  return *scan;
}

const sim::SimulatedScan& PlanningScan() {
  static const sim::SimulatedScan* scan = Simulate(200'000);
  return *scan;
}

std::string XyzBytes(const PointCloud& cloud) {
  std::string bytes(cloud.size() * 12, '\0');
  std::memcpy(bytes.data(), cloud.points.data(), bytes.size());
  return bytes;
}

rpc::ServerOptions TestServerOptions() {
  rpc::ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.shutdown_deadline_s = 2;
  return o;
}

std::unique_ptr<rpc::Server> StartServer(const rpc::ServerOptions& options, const std::string& dir,
                                         bool with_planning) {
  absl::StatusOr<std::unique_ptr<rpc::Server>> server = rpc::Server::Create(options, "test");
  EXPECT_TRUE(server.ok()) << server.status();
  if (!server.ok()) return nullptr;
  scan_server::ScanStoreOptions so;
  so.data_dir = dir;
  so.file_root = dir;  // the tests' scan files are written beside the store
  auto scan = scan_server::MakeScanService(so, &(*server)->pool());
  EXPECT_TRUE(scan.ok()) << scan.status();
  (*server)->AddService(*std::move(scan), scan_server::kScanServiceName,
                        scan_server::ScanServiceRoles());
  if (with_planning) {
    planning_server::PlanStoreOptions po;
    po.data_dir = dir;
    po.scan_data_dir = dir;
    auto planning = planning_server::MakePlanningService(po, &(*server)->pool());
    EXPECT_TRUE(planning.ok()) << planning.status();
    (*server)->AddService(*std::move(planning), planning_server::kPlanningServiceName,
                          planning_server::PlanningServiceRoles());
  }
  const absl::Status started = (*server)->Start();
  EXPECT_TRUE(started.ok()) << started;
  return *std::move(server);
}

std::shared_ptr<grpc::Channel> LoopbackChannel(int port) {
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(64 << 20);  // so the 5 MB test message leaves the client
  args.SetMaxReceiveMessageSize(64 << 20);
  return grpc::CreateCustomChannel(absl::StrCat("127.0.0.1:", port),
                                   grpc::InsecureChannelCredentials(), args);
}

v1::ScanHeader HeaderFor(const std::string& scan_id, const std::string& bytes) {
  v1::ScanHeader h;
  h.set_scan_id(scan_id);
  h.set_ball_id("ball-" + scan_id);
  h.set_point_count(bytes.size() / 12);
  h.set_layout(v1::CLOUD_LAYOUT_XYZ_F32_LE);
  h.set_units(v1::UNITS_MILLIMETRES);
  h.set_total_bytes(bytes.size());
  h.set_sha256_hex(Sha256Hex(bytes));
  return h;
}

grpc::Status Upload(v1::ScanService::Stub* stub, const v1::ScanHeader& header,
                    const std::string& bytes, std::size_t chunk_bytes,
                    v1::UploadScanResponse* response, bool send_header,
                    grpc::ClientContext* context) {
  grpc::ClientContext local;
  grpc::ClientContext* ctx = context ? context : &local;
  v1::UploadScanResponse resp;
  std::unique_ptr<grpc::ClientWriter<v1::UploadScanRequest>> w = stub->UploadScan(ctx, &resp);
  v1::UploadScanRequest req;
  bool ok = true;
  if (send_header) {
    *req.mutable_header() = header;
    ok = w->Write(req);
  }
  for (std::size_t off = 0; ok && chunk_bytes > 0 && off < bytes.size(); off += chunk_bytes) {
    req.set_chunk(bytes.substr(off, chunk_bytes));
    ok = w->Write(req);  // false once the server has finished the call (e.g. with an error)
  }
  w->WritesDone();
  grpc::Status s = w->Finish();
  if (response) *response = resp;
  return s;
}

namespace {

class ReflectionLister final : public grpc::ClientBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
 public:
  explicit ReflectionLister(const std::shared_ptr<grpc::Channel>& channel) : stub_(channel) {
    // ServerReflectionRequest { list_services = 7: "" }, encoded by hand.
    static const char kRequest[] = {0x3a, 0x00};
    grpc::Slice slice(kRequest, sizeof(kRequest));
    request_ = grpc::ByteBuffer(&slice, 1);
    ctx_.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    stub_.PrepareBidiStreamingCall(&ctx_,
                                   "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                   grpc::StubOptions(), this);
    StartWrite(&request_);
    StartRead(&response_);
    StartCall();
  }
  void OnWriteDone(bool) override { StartWritesDone(); }
  void OnReadDone(bool ok) override {
    if (!ok) return;
    std::vector<grpc::Slice> slices;
    if (response_.Dump(&slices).ok()) {
      for (const auto& s : slices)
        bytes_.append(reinterpret_cast<const char*>(s.begin()), s.size());
    }
    StartRead(&response_);
  }
  void OnDone(const grpc::Status& s) override { done_.set_value(s); }
  grpc::Status Wait(std::string* bytes) {
    grpc::Status s = done_.get_future().get();
    *bytes = bytes_;
    return s;
  }

 private:
  grpc::GenericStub stub_;
  grpc::ClientContext ctx_;
  grpc::ByteBuffer request_, response_;
  std::string bytes_;
  std::promise<grpc::Status> done_;
};

}  // namespace

grpc::Status ListServicesViaReflection(const std::shared_ptr<grpc::Channel>& channel,
                                       std::string* response_bytes) {
  ReflectionLister lister(channel);
  return lister.Wait(response_bytes);
}

TestPki MakeTestPki() {
  TestPki p;
  if (std::system("openssl version > /dev/null 2>&1") != 0) return p;
  p.dir = MakeTempDir("pki");
  const std::string d = p.dir;
  const std::string ec = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
  const std::string script = absl::StrCat(
      "set -e; cd ", d, "; exec > openssl.log 2>&1;", "openssl req -x509 ", ec,
      " -keyout ca.key -out ca.pem -days 2 -subj /CN=inkcell-test-ca;", "openssl req -x509 ", ec,
      " -keyout foreign-ca.key -out foreign-ca.pem -days 2 -subj /CN=foreign-ca;",
      "printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\\n' > server.ext;",
      "printf 'subjectAltName=DNS:test-client\\nextendedKeyUsage=clientAuth\\n' > client.ext;",
      "openssl req ", ec, " -keyout server.key -out server.csr -subj /CN=localhost;",
      "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 ",
      "-extfile server.ext -out server.pem;", "openssl req ", ec,
      " -keyout client.key -out client.csr -subj /CN=test-client;",
      "openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 ",
      "-extfile client.ext -out client.pem;", "openssl req ", ec,
      " -keyout foreign.key -out foreign.csr -subj /CN=intruder;",
      "openssl x509 -req -in foreign.csr -CA foreign-ca.pem -CAkey foreign-ca.key ",
      "-CAcreateserial -days 2 -extfile client.ext -out foreign.pem;");
  if (std::system(script.c_str()) != 0) {
    ADD_FAILURE() << "openssl failed; see " << d << "/openssl.log";
    return TestPki{};
  }
  p.ca = d + "/ca.pem";
  p.server_cert = d + "/server.pem";
  p.server_key = d + "/server.key";
  p.client_cert = d + "/client.pem";
  p.client_key = d + "/client.key";
  p.foreign_cert = d + "/foreign.pem";
  p.foreign_key = d + "/foreign.key";
  return p;
}

}  // namespace inkcell::testing
