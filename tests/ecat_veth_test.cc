// The EtherCAT bus on a real wire: a veth pair in a network namespace of its own, the slave
// simulator (`inkcell-ecat-sim`) on one end and the master (`inkcell execute`) on the other,
// as two processes, with tshark capturing the master's end. Checks the recorded feedback
// against the trajectory and, from tshark's own decoding, that the frames are valid EtherCAT:
// commands and addresses, the working counter 24 of every LRW in OP, CoE SDO requests decoded.
// Needs root, `ip` and tshark; skips (saying why) without them. The machine is shared: both
// processes run SCHED_FIFO and a cyclic reply may take up to 20 cycles before it counts as lost,
// so scheduling delays do not stop the run (this test checks the protocol, not the timing).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/file_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "services/motion/core/cell.h"
#include "services/motion/core/trajectory.h"

namespace {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

bool Have(const char* tool) {
  return std::system(absl::StrCat("command -v ", tool, " > /dev/null 2>&1").c_str()) == 0;
}

int Sh(const std::string& cmd) { return std::system(cmd.c_str()); }

// Starts `argv` with stdout and stderr redirected to files; returns the pid.
pid_t Spawn(const std::vector<std::string>& argv, const std::string& out, const std::string& err) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (!freopen(out.c_str(), "w", stdout) || !freopen(err.c_str(), "w", stderr)) _exit(127);
    std::vector<char*> a;
    for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    execvp(a[0], a.data());
    _exit(127);
  }
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

bool WaitForText(const std::string& path, const std::string& text, int timeout_ms) {
  for (int i = 0; i < timeout_ms / 20; ++i) {
    if (ReadFile(path).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// A network namespace with a veth pair A–B inside, IPv6 off; deleted (with the veths and
// everything still running in it) on destruction.
class VethNamespace {
 public:
  VethNamespace() {
    const std::string pid = std::to_string(getpid());
    ns_ = "inkecat" + pid;
    a_ = "ecm" + pid;
    b_ = "ecs" + pid;
    ok_ = Sh(absl::StrCat("ip netns add ", ns_)) == 0;
    created_ = ok_;
    ok_ =
        ok_ && Sh(absl::StrCat("ip -n ", ns_, " link add ", a_, " type veth peer name ", b_)) == 0;
    ok_ = ok_ && Sh(absl::StrCat("ip netns exec ", ns_, " sysctl -qw net.ipv6.conf.", a_,
                                 ".disable_ipv6=1 net.ipv6.conf.", b_, ".disable_ipv6=1")) == 0;
    ok_ = ok_ && Sh(absl::StrCat("ip -n ", ns_, " link set ", a_, " up")) == 0;
    ok_ = ok_ && Sh(absl::StrCat("ip -n ", ns_, " link set ", b_, " up")) == 0;
  }
  ~VethNamespace() {
    for (pid_t p : children_) {
      kill(p, SIGKILL);
      waitpid(p, nullptr, 0);
    }
    if (created_) Sh(absl::StrCat("ip netns del ", ns_, " 2>/dev/null"));
  }
  bool ok() const { return ok_; }
  const std::string& master_if() const { return a_; }
  const std::string& sim_if() const { return b_; }
  // argv prefixed with `ip netns exec NS`.
  std::vector<std::string> In(std::vector<std::string> argv) const {
    argv.insert(argv.begin(), {"ip", "netns", "exec", ns_});
    return argv;
  }
  pid_t Start(const std::vector<std::string>& argv, const std::string& out,
              const std::string& err) {
    const pid_t p = Spawn(In(argv), out, err);
    children_.push_back(p);
    return p;
  }
  // Signals a started process and waits for it.
  int Stop(pid_t p, int sig) {
    kill(p, sig);
    const int rc = Wait(p);
    std::erase(children_, p);
    return rc;
  }
  int Join(pid_t p) {
    const int rc = Wait(p);
    std::erase(children_, p);
    return rc;
  }

 private:
  std::string ns_, a_, b_;
  bool ok_ = false, created_ = false;
  std::vector<pid_t> children_;
};

// Missed replies in a row a run tolerates (the drives hold their last setpoint meanwhile): the
// build machine's kernel does not preempt (PREEMPT_NONE), and at load 7 a SCHED_FIFO master and
// simulator were held off for 19 ms (4 replies lost at a 20-cycle reply timeout). These tests are
// about the wire, not the machine's latency; a real cell keeps the default 0 on an RT kernel.
constexpr char kStallTolerance[] = "25";

class EcatVethTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (geteuid() != 0) GTEST_SKIP() << "needs root (network namespace, veth, raw sockets)";
    if (!Have("ip")) GTEST_SKIP() << "needs the `ip` tool (iproute2)";
    if (!Have("tshark")) GTEST_SKIP() << "needs tshark (Debian package tshark)";
    if (!Have("chrt")) GTEST_SKIP() << "needs chrt (util-linux)";
    char tmpl[] = "/tmp/inkcell_veth_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    if (!dir_.empty()) Sh(absl::StrCat("rm -rf ", dir_));
  }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }

  // Captures the master's end into wire.pcap; the capture's pid once it is live, -1 otherwise.
  // dumpcap writes the file itself: through tshark, which reads dumpcap's pipe, the start of a
  // capture went missing under load (the drift compensation's 15 000-frame burst follows the
  // bring-up within a second); -B is a kernel buffer for that burst. dumpcap says "Capturing on"
  // when it has opened the interface, a moment before frames are captured (the first ~0.5 s of
  // a run went missing without the wait); the master's first frames (the station addresses)
  // follow within milliseconds of its start.
  pid_t StartCapture(VethNamespace& net) {
    const pid_t pid = net.Start({"dumpcap", "-i", net.master_if(), "-f", "ether proto 0x88a4", "-B",
                                 "256", "-w", Path("wire.pcap")},
                                Path("tshark.out"), Path("tshark.err"));
    if (!WaitForText(Path("tshark.err"), "Capturing on", 10000)) return -1;
    std::this_thread::sleep_for(std::chrono::seconds(1));
    return pid;
  }

  // 0.8 s: every axis out by ±0.2 rad and back from 0, valve on in the middle 80 %.
  std::string WriteTrajectory() {
    inkcell::motion::Trajectory t;
    const double T = 0.8;
    for (int k = 0; k <= 800; ++k) {
      inkcell::motion::TrajectorySample s;
      s.t = k * 0.001;
      const double u = s.t / T;
      for (int j = 0; j < 7; ++j) {
        s.q[j] = 0.2 * (j % 2 == 0 ? 1.0 : -0.8) * 0.5 * (1 - std::cos(2 * std::numbers::pi * u));
      }
      s.valve = u >= 0.1 && u < 0.9;
      t.samples.push_back(s);
    }
    traj_ = t;
    const std::string p = Path("traj.csv");
    EXPECT_TRUE(inkcell::motion::WriteTrajectoryCsv(p, t).ok());
    return p;
  }

  std::string dir_;
  inkcell::motion::Trajectory traj_;
};

std::vector<std::string> Lines(const std::string& text) {
  return absl::StrSplit(text, '\n', absl::SkipEmpty());
}

unsigned Hex(absl::string_view s) {
  unsigned v = 0;
  EXPECT_TRUE(absl::SimpleHexAtoi(s, &v)) << s;
  return v;
}

TEST_F(EcatVethTest, RunsATrajectoryOverVethAndTheWireIsValidEthercat) {
  VethNamespace net;
  ASSERT_TRUE(net.ok()) << "could not create the namespace and veth pair";
  const std::string traj = WriteTrajectory();
  const pid_t sim = net.Start({"chrt", "-f", "40", INKCELL_ECAT_SIM, "--interface", net.sim_if(),
                               "--stats", Path("stats.json")},
                              Path("sim.out"), Path("sim.err"));
  ASSERT_TRUE(WaitForText(Path("sim.out"), "inkcell-ecat-sim:", 5000)) << ReadFile(Path("sim.err"));
  const pid_t tshark = StartCapture(net);
  ASSERT_GT(tshark, 0) << ReadFile(Path("tshark.err"));
  const pid_t master =
      net.Start({INKCELL_CLI, "execute", "--trajectory", traj, "--bus", "raw:" + net.master_if(),
                 "--record", Path("feedback.csv"), "--reply-timeout-cycles", "20", "--rt-priority",
                 "40", "--wkc-error-tolerance", kStallTolerance},
                Path("master.out"), Path("master.err"));
  const int master_rc = net.Join(master);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // tshark writes the last frames
  net.Stop(tshark, SIGINT);
  EXPECT_EQ(net.Stop(sim, SIGTERM), 0) << ReadFile(Path("sim.err"));
  ASSERT_EQ(master_rc, 0) << ReadFile(Path("master.out")) << ReadFile(Path("master.err"));
  EXPECT_NE(ReadFile(Path("master.out")).find("\"result\":\"completed\""), std::string::npos);

  // The feedback against the trajectory.
  const std::vector<std::string> rows = Lines(ReadFile(Path("feedback.csv")));
  ASSERT_GT(rows.size(), traj_.samples.size() + 1);
  ASSERT_EQ(rows[0], "# inkcell.feedback/1");
  ASSERT_EQ(rows[1].rfind("t,q1,q2,q3,q4,q5,q6,q7,valve,target_q1,", 0), 0u) << rows[1];
  std::size_t run = 0;
  for (std::size_t i = 2; i < rows.size(); ++i) {
    const std::vector<std::string> f = absl::StrSplit(rows[i], ',');
    ASSERT_EQ(f.size(), 18u) << rows[i];
    if (f[17] != "run") continue;
    const inkcell::motion::TrajectorySample& s = traj_.samples[run];
    for (int j = 0; j < 7; ++j) {
      double q = 0, target = 0;
      ASSERT_TRUE(absl::SimpleAtod(f[1 + j], &q) && absl::SimpleAtod(f[9 + j], &target));
      EXPECT_NEAR(target, s.q[j], 1e-5) << "row " << i << " q" << j + 1;
      EXPECT_NEAR(q, s.q[j], 0.012) << "row " << i << " q" << j + 1;
    }
    EXPECT_EQ(f[8], s.valve ? "1" : "0") << i;
    EXPECT_EQ(f[16], "24") << i;
    ++run;
  }
  EXPECT_EQ(run, traj_.samples.size());
  const nlohmann::json stats = nlohmann::json::parse(ReadFile(Path("stats.json")));
  for (int j = 0; j < 7; ++j) {
    EXPECT_NEAR(stats["drives"][j]["position_rad"].get<double>(), traj_.samples.back().q[j], 6e-4);
  }
  EXPECT_EQ(stats["valve_on_transitions"].get<int>(), 1);

  // The wire, as tshark decodes it: one line per frame.
  const std::string fields = Path("fields.txt");
  ASSERT_EQ(Sh(absl::StrCat("tshark -r ", Path("wire.pcap"),
                            " -T fields -E separator=/t -e ecat.cmd -e ecat.adp -e ecat.ado "
                            "-e ecat.lad -e ecat.cnt -e ecat.reg.alstatus > ",
                            fields, " 2>/dev/null")),
            0);
  // APWR FP* B* LRW, ARMW (static drift compensation), FRMW (the reference clock every cycle).
  const std::set<unsigned> commands = {0x02, 0x04, 0x05, 0x07, 0x08, 0x0c, 0x0d, 0x0e};
  std::map<unsigned, int> seen;
  int lrw_in_op = 0, requests = 0, replies = 0;
  for (const std::string& line : Lines(ReadFile(fields))) {
    const std::vector<std::string> f = absl::StrSplit(line, '\t');
    ASSERT_GE(f.size(), 5u) << line;
    const std::vector<std::string> cmd = absl::StrSplit(f[0], ','), adp = absl::StrSplit(f[1], ','),
                                   ado = absl::StrSplit(f[2], ','), cnt = absl::StrSplit(f[4], ',');
    ASSERT_EQ(cmd.size(), cnt.size()) << line;
    bool reply = false;
    for (const std::string& c : cnt) reply |= c != "0";
    std::size_t physical = 0;  // index into adp/ado (logical datagrams have none)
    for (std::size_t d = 0; d < cmd.size(); ++d) {
      const unsigned c = Hex(cmd[d]);
      ++seen[c];
      EXPECT_TRUE(commands.count(c)) << "unexpected command " << cmd[d] << " in " << line;
      if (c == 0x0c) {
        EXPECT_EQ(f[3], "0x00010000") << line;
        continue;
      }
      ASSERT_LT(physical, adp.size()) << line;
      const unsigned a = Hex(adp[physical]), o = Hex(ado[physical]);
      ++physical;
      if (c == 0x0d || c == 0x0e) {  // the reference clock's system time, 8 bytes
        EXPECT_EQ(o, 0x0910u) << line;
      }
      if (c == 0x04 || c == 0x05 || c == 0x0e) {  // configured address: a station 0x1001..0x1008
        EXPECT_GE(a, 0x1001u) << line;
        EXPECT_LE(a, 0x1008u) << line;
        if (c != 0x0e) {
          EXPECT_LE(std::stoi(cnt[d]), 1) << line;  // one slave answers (0 in the request)
        }
      }
      if (c == 0x02) {
        EXPECT_EQ(o, 0x0010u) << line;  // APWR only sets station addresses
      }
      EXPECT_TRUE(o < 0x0a00 || (o >= 0x1000 && o < 0x1200))
          << "register 0x" << std::hex << o << " in " << line;
    }
    if (reply) {
      ++replies;
      // The LRW follows the FRMW of the reference clock in every cyclic frame.
      const auto lrw = std::find(cmd.begin(), cmd.end(), "0x0c");
      if (lrw != cmd.end() && f.size() >= 6 && f[5] == "0x0008") {  // all slaves in OP
        EXPECT_EQ(cnt[static_cast<std::size_t>(lrw - cmd.begin())], "24") << line;
        ++lrw_in_op;
      }
    } else {
      ++requests;
    }
  }
  EXPECT_GE(lrw_in_op, static_cast<int>(traj_.samples.size()));
  EXPECT_GT(requests, 1000);
  EXPECT_GE(replies, requests - 5);  // a frame or two may straddle the capture's start
  EXPECT_GT(seen[0x02], 0);
  EXPECT_GT(seen[0x07], 0);
  EXPECT_GT(seen[0x0d], 1000);  // compensation frames (a capture may lose some of the burst)
  EXPECT_GE(seen[0x0e], 2 * static_cast<int>(traj_.samples.size()));

  // CoE: the SDO requests of the configuration, decoded by tshark.
  ASSERT_EQ(Sh(absl::StrCat("tshark -r ", Path("wire.pcap"),
                            " -Y ecat_mailbox.coe.sdoreq -T fields -e ecat_mailbox.coe.sdoidx "
                            "-e ecat_mailbox.coe.abortcode > ",
                            Path("coe.txt"), " 2>/dev/null")),
            0);
  std::set<std::string> objects;
  int sdo_requests = 0;
  for (const std::string& line : Lines(ReadFile(Path("coe.txt")))) {
    const std::vector<std::string> f = absl::StrSplit(line, '\t');
    objects.insert(f[0]);
    ++sdo_requests;
  }
  EXPECT_GT(sdo_requests, 7 * 20);
  for (const char* o : {"0x1000", "0x1008", "0x2000", "0x1c12", "0x1600", "0x1c13", "0x1a00",
                        "0x6060", "0x6065", "0x6066", "0x605a", "0x607d", "0x1c32"}) {
    EXPECT_TRUE(objects.count(o)) << "no SDO request for " << o << " decoded";
  }
}

TEST_F(EcatVethTest, ADriveFaultOnTheWireStopsEverythingAndTurnsTheValveOff) {
  VethNamespace net;
  ASSERT_TRUE(net.ok()) << "could not create the namespace and veth pair";
  const std::string traj = WriteTrajectory();
  const pid_t sim = net.Start({"chrt", "-f", "40", INKCELL_ECAT_SIM, "--interface", net.sim_if(),
                               "--fault", "drive-fault:5@300", "--stats", Path("stats.json")},
                              Path("sim.out"), Path("sim.err"));
  ASSERT_TRUE(WaitForText(Path("sim.out"), "inkcell-ecat-sim:", 5000)) << ReadFile(Path("sim.err"));
  const pid_t master = net.Start(
      {INKCELL_CLI, "execute", "--trajectory", traj, "--bus", "raw:" + net.master_if(), "--record",
       Path("feedback.csv"), "--reply-timeout-cycles", "20", "--rt-priority", "40"},
      Path("master.out"), Path("master.err"));
  const int master_rc = net.Join(master);
  EXPECT_EQ(net.Stop(sim, SIGTERM), 0) << ReadFile(Path("sim.err"));
  EXPECT_EQ(master_rc, 1) << ReadFile(Path("master.out"));
  const std::string err = ReadFile(Path("master.err"));
  EXPECT_NE(err.find("drive q5"), std::string::npos) << err;
  EXPECT_NE(err.find("0x5530"), std::string::npos) << err;
  const nlohmann::json stats = nlohmann::json::parse(ReadFile(Path("stats.json")));
  EXPECT_FALSE(stats["io"][0]["valve_on"].get<bool>());
  EXPECT_EQ(stats["valve_on_transitions"].get<int>(), 1);
  for (const auto& d : stats["drives"]) EXPECT_NE(d["state"], "Operation enabled");
  // No setpoint changes after the stop, valve off.
  const std::vector<std::string> rows = Lines(ReadFile(Path("feedback.csv")));
  std::string hold;
  for (const std::string& r : rows) {
    const std::vector<std::string> f = absl::StrSplit(r, ',');
    if (f.size() != 18 || (f[17] != "stop" && f[17] != "disable")) continue;
    const std::string targets = absl::StrJoin(f.begin() + 9, f.begin() + 16, ",");
    if (hold.empty()) hold = targets;
    EXPECT_EQ(targets, hold);
    EXPECT_EQ(f[8], "0");
  }
  EXPECT_FALSE(hold.empty());
}

// A mixed chain over the wire: drives from an ESI file in two revisions (SYNC0, SYNC0 + SYNC1),
// compact drives, the ESI terminal, each DC clock off by its own ppm; the cell file names the
// ESI files by paths relative to itself. The run completes and tshark finds no malformed frame.
TEST_F(EcatVethTest, AMixedEsiChainWithDriftingClocksRunsOverVeth) {
  VethNamespace net;
  ASSERT_TRUE(net.ok()) << "could not create the namespace and veth pair";
  const std::string traj = WriteTrajectory();
  const std::string testdata =
      std::string(INKCELL_SOURCE_DIR) + "/services/motion/ethercat/testdata/";
  ASSERT_EQ(Sh(absl::StrCat("cp ", testdata, "esi_servo_line.xml ", testdata,
                            "esi_io_terminal.xml ", dir_)),
            0);
  inkcell::motion::Cell cell = inkcell::motion::DefaultCell();
  std::vector<std::string> profiles;
  for (int p = 0; p < 7; ++p) {
    inkcell::motion::BusSlave b;
    b.axis = p + 1;
    if (p % 3 == 2) {  // compact drives at 3 and 6
      b.vendor = 0x00000ACE;
      b.product = 0x00402002;
      b.revision = 1;
      profiles.push_back(absl::StrCat(p + 1, "=compact-drive"));
    } else {
      const std::uint32_t rev = p % 2 == 0 ? 0x00010003 : 0x00010004;
      b.esi = "esi_servo_line.xml";
      b.vendor = 0x00E5A001;
      b.product = 0x200;
      b.revision = rev;
      profiles.push_back(
          absl::StrCat(p + 1, "=esi:", Path("esi_servo_line.xml"), "#0x200/0x", absl::Hex(rev)));
    }
    cell.bus.push_back(b);
  }
  inkcell::motion::BusSlave io;
  io.role = inkcell::motion::BusSlave::Role::kValveIo;
  io.esi = "esi_io_terminal.xml";
  io.identity_in_file = false;
  cell.bus.push_back(io);
  profiles.push_back(absl::StrCat("8=esi:", Path("esi_io_terminal.xml")));
  {
    std::ofstream f(Path("cell.json"));
    f << inkcell::motion::CellToJson(cell);
  }
  std::vector<std::string> argv = {"chrt",
                                   "-f",
                                   "40",
                                   INKCELL_ECAT_SIM,
                                   "--interface",
                                   net.sim_if(),
                                   "--dc_drift_ppm",
                                   "0,40,-25,60,-10,15,-45,0"};
  for (const std::string& p : profiles) argv.insert(argv.end(), {"--profile", p});
  const pid_t sim = net.Start(argv, Path("sim.out"), Path("sim.err"));
  ASSERT_TRUE(WaitForText(Path("sim.out"), "inkcell-ecat-sim:", 5000)) << ReadFile(Path("sim.err"));
  const pid_t tshark = StartCapture(net);
  ASSERT_GT(tshark, 0) << ReadFile(Path("tshark.err"));
  const pid_t master =
      net.Start({INKCELL_CLI, "execute", "--trajectory", traj, "--cell", Path("cell.json"), "--bus",
                 "raw:" + net.master_if(), "--reply-timeout-cycles", "20", "--rt-priority", "40",
                 "--wkc-error-tolerance", kStallTolerance},
                Path("master.out"), Path("master.err"));
  const int master_rc = net.Join(master);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  net.Stop(tshark, SIGINT);
  EXPECT_EQ(net.Stop(sim, SIGTERM), 0) << ReadFile(Path("sim.err"));
  ASSERT_EQ(master_rc, 0) << ReadFile(Path("master.out")) << ReadFile(Path("master.err"));
  EXPECT_NE(ReadFile(Path("master.out")).find("\"result\":\"completed\""), std::string::npos);
  ASSERT_EQ(Sh(absl::StrCat("tshark -r ", Path("wire.pcap"), " -Y _ws.malformed > ",
                            Path("malformed.txt"), " 2>/dev/null")),
            0);
  EXPECT_EQ(ReadFile(Path("malformed.txt")), "");
}

// The CLI without root: the simulator in-process (--bus sim); exit codes 0 / 1 / 2; the
// operation ledger with --data-dir.
TEST(ExecuteCliTest, InMemoryBusExitCodesAndSummary) {
  char tmpl[] = "/tmp/inkcell_exec_XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::string dir = tmpl;
  inkcell::motion::Trajectory t;
  for (int k = 0; k <= 400; ++k) {
    inkcell::motion::TrajectorySample s;
    s.t = k * 0.001;
    for (int j = 0; j < 7; ++j) s.q[j] = 0.05 * (1 - std::cos(2 * std::numbers::pi * s.t / 0.4));
    s.valve = k > 100 && k < 300;
    t.samples.push_back(s);
  }
  ASSERT_TRUE(inkcell::motion::WriteTrajectoryCsv(dir + "/traj.csv", t).ok());
  const std::string cli = INKCELL_CLI;
  auto run = [&](const std::string& args) {
    const int rc = Sh(absl::StrCat(cli, " execute --trajectory ", dir, "/traj.csv ", args, " > ",
                                   dir, "/out.txt 2> ", dir, "/err.txt"));
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  EXPECT_EQ(run("--bus sim --record " + dir + "/fb.csv"), 0) << ReadFile(dir + "/err.txt");
  const std::string out = ReadFile(dir + "/out.txt");
  EXPECT_NE(out.find("in-memory"), std::string::npos) << out;
  EXPECT_NE(out.find("WKC errors 0"), std::string::npos) << out;
  const std::vector<std::string> lines = Lines(out);
  ASSERT_FALSE(lines.empty());
  const nlohmann::json j = nlohmann::json::parse(lines.back());  // last line: JSON summary
  EXPECT_EQ(j["result"], "completed");
  EXPECT_EQ(j["per_run"][0]["wkc_errors"], 0);
  EXPECT_EQ(ReadFile(dir + "/fb.csv")
                .rfind("# inkcell.feedback/1\nt,q1,q2,q3,q4,q5,q6,q7,valve,target_q1", 0),
            0u);
  // An e-stop in the simulator: stopped, exit 1, the reason on stderr.
  EXPECT_EQ(run("--bus sim --sim-faults estop@150"), 1);
  EXPECT_NE(ReadFile(dir + "/err.txt").find("e-stop"), std::string::npos)
      << ReadFile(dir + "/err.txt");
  // Refused: a bus cycle that is not the trajectory's step.
  EXPECT_EQ(run("--bus sim --cycle-ms 2"), 1);
  EXPECT_NE(ReadFile(dir + "/err.txt").find("refused"), std::string::npos);
  // Usage errors.
  EXPECT_EQ(run(""), 2);
  EXPECT_EQ(run("--bus nowhere"), 2);
  EXPECT_NE(ReadFile(dir + "/err.txt").find("'raw:IFNAME' or 'sim'"), std::string::npos)
      << ReadFile(dir + "/err.txt");
  EXPECT_EQ(run("--bus raw:"), 2);
  EXPECT_EQ(run("--bus in-memory"), 2);
  EXPECT_EQ(run("--bus raw:eth0 --sim-faults estop@150"), 2);
  EXPECT_EQ(run("--bus sim --data-dir " + dir + "/data"), 2);  // needs --operation-id
  // With a data dir: recorded before anything moves, and never run twice.
  EXPECT_EQ(run("--bus sim --data-dir " + dir + "/data --operation-id op-1"), 0)
      << ReadFile(dir + "/err.txt");
  EXPECT_NE(ReadFile(dir + "/out.txt").find("operation op-1 recorded"), std::string::npos)
      << ReadFile(dir + "/out.txt");
  EXPECT_EQ(run("--bus sim --data-dir " + dir + "/data --operation-id op-1"), 1);
  EXPECT_NE(ReadFile(dir + "/err.txt").find("already ran (completed)"), std::string::npos)
      << ReadFile(dir + "/err.txt");
  EXPECT_NE(ReadFile(dir + "/out.txt").find("ALREADY_EXISTS"), std::string::npos)
      << ReadFile(dir + "/out.txt");
  EXPECT_EQ(run("--bus sim --repeat 0"), 2);
  Sh("rm -rf " + dir);
}

}  // namespace
