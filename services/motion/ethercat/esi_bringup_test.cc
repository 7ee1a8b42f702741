// The master with a cell file whose bus section names ESI files (esi.h) against a simulator
// whose devices come from the same files (sim/ecat/esi_device.h): a servo drive line in two
// revisions (SYNC0 with AssignActivate 0x0300, SYNC0 + SYNC1 with 0x0700, configurable vs fixed
// PDOs) and a terminal without mailbox. The identity, the wanted PDO entries and AssignActivate
// come from the file; a file that lacks the device is refused before the bus is touched; a
// fixed 0x0300 would not bring the 0x0700 drives to OP. Counts per radian: the drives'
// 0x608F/0x6091/0x6092 against the cell's, a disagreement reported.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "gtest/gtest.h"
#include "services/motion/core/cell.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/executor_bus_config.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/ethercat/test_trajectory.h"
#include "sim/ecat/in_process_bus.h"
#include "sim/ecat/master_on_sim.h"

namespace inkcell::ethercat {
namespace {

const std::string kEsiDir = std::string(INKCELL_SOURCE_DIR) + "/services/motion/ethercat/testdata/";
const std::string kEsiDrives = kEsiDir + "esi_servo_line.xml";
const std::string kEsiTerminal = kEsiDir + "esi_io_terminal.xml";
constexpr std::uint32_t kVendor = 0x00E5A001;
constexpr std::uint32_t kProduct = 0x200;

// Drive i: revision 3 (0x0300, configurable PDOs) on even positions, 4 (0x0700, fixed) on odd.
std::uint32_t RevisionAt(int i) { return i % 2 == 0 ? 0x00010003 : 0x00010004; }

ecat_sim::SimOptions EsiChain() {
  ecat_sim::SimOptions o;
  o.seed = 5;
  for (int i = 0; i < 7; ++i) o.esi_slaves.push_back({i, kEsiDrives, kProduct, RevisionAt(i)});
  o.esi_slaves.push_back({7, kEsiTerminal, 0, 0});
  return o;
}

// The bus section: drives by file and identity (the file has two), the terminal by file alone.
motion::Cell EsiCell() {
  motion::Cell cell = motion::DefaultCell();
  for (int p = 0; p < 7; ++p) {
    motion::BusSlave b;
    b.role = motion::BusSlave::Role::kAxis;
    b.axis = p + 1;
    b.esi = kEsiDrives;
    b.vendor = kVendor;
    b.product = kProduct;
    b.revision = RevisionAt(p);
    cell.bus.push_back(b);
  }
  motion::BusSlave io;
  io.role = motion::BusSlave::Role::kValveIo;
  io.esi = kEsiTerminal;
  io.identity_in_file = false;
  cell.bus.push_back(io);
  return cell;
}

TEST(EsiBringUpTest, ChainFromEsiFilesRunsATrajectoryWithEachDevicesAssignActivate) {
  SimBusRun run = StartSimBus(EsiChain());
  const motion::Cell cell = EsiCell();
  BusConfig cfg = MakeBusConfig(cell, run.options);
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*run.master, cfg);
  ASSERT_TRUE(up.ok()) << up.status();
  for (int i = 0; i < 7; ++i) {
    const ConfiguredSlave& c = up->configured[i];
    EXPECT_EQ(up->slaves[i].identity, (SlaveIdentity{kVendor, kProduct, RevisionAt(i)}));
    EXPECT_EQ(c.sync_type, 2);
    EXPECT_EQ(c.assign_activate, i % 2 == 0 ? 0x0300 : 0x0700) << "slave " << i + 1;
    EXPECT_EQ(c.pd.output_start, 0x1800);
    EXPECT_EQ(c.pd.input_start, 0x1C00);
    // Revision 4 fixes its PDOs without 0x60F4; revision 3 takes the file's entries.
    EXPECT_EQ(c.following_error, i % 2 == 0 ? 6 : -1);
  }
  EXPECT_EQ(up->configured[7].spec.identity, (SlaveIdentity{kVendor, 0x1010, 2}));
  EXPECT_EQ(up->configured[7].pd.output_sm, 0);
  EXPECT_TRUE(up->notes.empty()) << absl::StrJoin(up->notes, "; ");

  SimBusRun again = StartSimBus(EsiChain());
  const motion::Trajectory traj = OutAndBack(0.6, {0.05, -0.08, 0.11, -0.14, 0.17, -0.20, 0.23});
  absl::StatusOr<ExecutionResult> r = Execute(*again.master, traj, cell, again.options, nullptr);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->completed) << r->reason_text;
  EXPECT_EQ(r->wkc_errors, 0);
}

TEST(EsiBringUpTest, AFixedSync0ActivationDoesNotBringTheSync1DrivesToOp) {
  SimBusRun run = StartSimBus(EsiChain());
  BusConfig cfg = MakeBusConfig(EsiCell(), run.options);
  for (SlaveSpec& s : cfg.slaves) s.assign_activate = 0x0300;  // what the master used to write
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*run.master, cfg);
  ASSERT_TRUE(up.ok()) << up.status();
  CellImage image(cfg, *up);
  const absl::Status st = EnterOp(*run.master, cfg, image, [](CellImage&) {});
  EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(st.message(),
            "slave 2 (0x1002) refused OP: AL status code 0x0030 invalid DC SYNC configuration "
            "(state SAFE-OP)");
}

TEST(EsiBringUpTest, AnEsiFileWithoutTheDeviceIsRefusedBeforeTheBusIsTouched) {
  SimBusRun run = StartSimBus(EsiChain());
  motion::Cell cell = EsiCell();
  cell.bus[2].revision = 0x00010009;
  const std::int64_t frames = run.sim->frames_sent();
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*run.master, MakeBusConfig(cell, run.options));
  EXPECT_EQ(up.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(up.status().message(),
            absl::StrCat("bus.slaves[2].esi: '", kEsiDrives,
                         "': no device product 0x00000200 revision 0x00010009 (mask 0xffffffff) in "
                         "the ESI file, which has product 0x00000200 revision 0x00010003, product "
                         "0x00000200 revision 0x00010004"));
  cell = EsiCell();
  cell.bus[0].identity_in_file = false;  // a file of two devices needs the identity
  up = BringUpToSafeOp(*run.master, MakeBusConfig(cell, run.options));
  EXPECT_EQ(up.status().message(),
            absl::StrCat("bus.slaves[0].esi: '", kEsiDrives,
                         "' describes 2 devices; give vendor, product and revision to choose one"));
  cell = EsiCell();
  cell.bus[7].esi = kEsiDir + "missing.xml";
  up = BringUpToSafeOp(*run.master, MakeBusConfig(cell, run.options));
  EXPECT_EQ(up.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(run.sim->frames_sent(), frames);
}

TEST(EsiBringUpTest, CellFileEsiPathsAreRelativeToTheCellFile) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "esi_cell_test";
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(kEsiTerminal, dir / "tio.xml",
                             std::filesystem::copy_options::overwrite_existing);
  motion::Cell cell = EsiCell();
  cell.bus[7].esi = "tio.xml";
  for (int p = 0; p < 7; ++p) cell.bus[p].esi.clear();
  std::ofstream(dir / "cell.json") << motion::CellToJson(cell);
  absl::StatusOr<motion::Cell> loaded = motion::LoadCell((dir / "cell.json").string());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->bus[7].esi, (dir / "tio.xml").string());
  EXPECT_FALSE(loaded->bus[7].identity_in_file);
  EXPECT_EQ(loaded->bus[7].vendor, 0u);
  EXPECT_TRUE(loaded->bus[0].identity_in_file);
}

TEST(EsiBringUpTest, DriveScalingObjectsAgainstTheCellsCountsPerRadian) {
  // The drives count 2^19 per revolution, the cell (executor) 2^20: reported, the cell's used.
  ecat_sim::SimOptions o;
  o.counts_per_rev = 1 << 19;
  o.drives = 2;
  o.profiles = {ecat_sim::DeviceProfile::kCspDrive, ecat_sim::DeviceProfile::kCompactDrive,
                ecat_sim::DeviceProfile::kValveIo};
  SimBusRun run = StartSimBus(o);
  BusConfig cfg;
  cfg.drives = 2;
  cfg.clock = &run.sim->clock();
  cfg.slaves.resize(3);
  cfg.slaves[0].identity = kDriveIdentity;
  cfg.slaves[1].axis = 1;
  cfg.slaves[1].identity = {kCellVendorId, 0x00402002, 1};
  cfg.slaves[2].role = SlaveRole::kValveIo;
  cfg.slaves[2].identity = kIoIdentity;
  for (int i = 0; i < 2; ++i) {
    cfg.drive_settings.emplace_back();
    cfg.drive_settings.back().axis_name = absl::StrCat("q", i + 1);
    cfg.drive_settings.back().counts_per_rad = kDefaultCountsPerRad;
  }
  absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*run.master, cfg);
  ASSERT_TRUE(up.ok()) << up.status();
  // csp-drive: feed constant 0x6092 = 2^19 / 1; compact-drive: 0x608F = 2^16 / 1 × gear 8 / 1.
  EXPECT_DOUBLE_EQ(up->configured[0].drive_counts_per_rad, kDefaultCountsPerRad / 2);
  EXPECT_DOUBLE_EQ(up->configured[1].drive_counts_per_rad, kDefaultCountsPerRad / 2);
  ASSERT_EQ(up->notes.size(), 2u);
  EXPECT_EQ(up->notes[1],
            "slave 2 (0x1002): 0x608F/0x6091/0x6092 give 83443.027 counts/rad, the cell uses "
            "166886.054 (the cell's value is used)");
}

}  // namespace
}  // namespace inkcell::ethercat
