#include "tests/attack/daemon.h"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/security/credentials.h"

namespace inkcell::attack {

namespace fs = std::filesystem;

namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// "listening on 127.0.0.1:41234 (bus: ...)" → "127.0.0.1:41234"; "" when no such line yet.
std::string ListeningAddress(const std::string& log) {
  for (absl::string_view line : absl::StrSplit(log, '\n')) {
    if (absl::ConsumePrefix(&line, "listening on ")) {
      return std::string(line.substr(0, line.find(' ')));
    }
  }
  return "";
}

}  // namespace

std::string DescribeWaitStatus(int status) {
  if (status < 0) return "ended (status unknown)";
  if (WIFEXITED(status)) return absl::StrCat("exited with status ", WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    return absl::StrCat("killed by signal ", sig, " (", ::strsignal(sig), ")",
                        WCOREDUMP(status) ? ", core dumped" : "");
  }
  return absl::StrCat("ended with wait status ", status);
}

absl::StatusOr<std::unique_ptr<Daemon>> Daemon::Start(const DaemonSpec& spec,
                                                      absl::Duration timeout) {
  // A program that cannot be executed (status 127) is being relinked right now in a shared
  // build tree: try again a few times.
  absl::StatusOr<std::unique_ptr<Daemon>> d = StartOnce(spec, timeout);
  for (int attempt = 0;
       attempt < 5 && !d.ok() && absl::StrContains(d.status().message(), "exited with status 127");
       ++attempt) {
    std::this_thread::sleep_for(std::chrono::seconds(2));
    d = StartOnce(spec, timeout);
  }
  return d;
}

absl::StatusOr<std::unique_ptr<Daemon>> Daemon::StartOnce(const DaemonSpec& spec,
                                                          absl::Duration timeout) {
  if (spec.argv.empty()) return absl::InvalidArgumentError("argv: empty");
  std::error_code ec;
  fs::create_directories(spec.cwd, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", spec.cwd, ": ", ec.message()));
  const int log_fd = ::open(spec.log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log_fd < 0) {
    return absl::InternalError(absl::StrCat("cannot open ", spec.log_path, ": ", errno));
  }
  // Everything the child needs is prepared before fork: after it only async-signal-safe calls.
  std::vector<char*> args;
  for (const std::string& a : spec.argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const char* cwd = spec.cwd.c_str();
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(log_fd);
    return absl::InternalError(absl::StrCat("fork: ", errno));
  }
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(126);
    ::dup2(log_fd, STDOUT_FILENO);
    ::dup2(log_fd, STDERR_FILENO);
    const int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, STDIN_FILENO);
    // No descriptor of the test (its inotify watch, its sockets) leaks into the daemon.
    ::syscall(SYS_close_range, 3U, ~0U, 0U);
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    if (::chdir(cwd) != 0) ::_exit(125);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  ::close(log_fd);
  std::unique_ptr<Daemon> d(new Daemon());
  d->spec_ = spec;
  d->pid_ = pid;
  const absl::Time deadline = absl::Now() + timeout;
  while (true) {
    d->address_ = ListeningAddress(ReadAll(spec.log_path));
    if (!d->address_.empty()) {
      d->channel();  // made here, once: probes call channel() from several threads
      return d;
    }
    if (d->Reap(false)) {
      return absl::UnavailableError(absl::StrCat(spec.name, " ", DescribeWaitStatus(d->status_),
                                                 " before it listened; log:\n", d->LogTail(15)));
    }
    if (absl::Now() > deadline) {
      d->Signal(SIGKILL);
      d->Reap(true);
      return absl::UnavailableError(absl::StrCat(spec.name, " did not listen within ",
                                                 absl::FormatDuration(timeout), "; log:\n",
                                                 d->LogTail(15)));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

Daemon::~Daemon() {
  if (!reaped_ && pid_ > 0) {
    ::kill(pid_, SIGKILL);
    Reap(true);
  }
}

std::shared_ptr<grpc::Channel> Daemon::channel() {
  if (channel_ == nullptr) {
    grpc::ChannelArguments args;
    // Error messages may be long when a daemon echoes client input; the attack wants to see
    // them rather than a client-side metadata error.
    args.SetInt(GRPC_ARG_MAX_METADATA_SIZE, 1 << 20);
    channel_ = grpc::CreateCustomChannel(address_, grpc::InsecureChannelCredentials(), args);
  }
  return channel_;
}

bool Daemon::Reap(bool block) {
  if (reaped_) return true;
  while (true) {
    int status = 0;
    const pid_t r = ::waitpid(pid_, &status, block ? 0 : WNOHANG);
    if (r == pid_) {
      reaped_ = true;
      status_ = status;
      return true;
    }
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {  // not our child any more: count it as gone
      reaped_ = true;
      return true;
    }
    return false;
  }
}

std::string Daemon::ExitDescription() {
  if (!Reap(false)) return "";
  return DescribeWaitStatus(status_);
}

void Daemon::Signal(int sig) {
  if (!reaped_ && pid_ > 0) ::kill(pid_, sig);
}

Daemon::Stop Daemon::Terminate(absl::Duration grace) {
  Stop s;
  if (Reap(false)) {
    s.exited_in_time = true;
    s.how = DescribeWaitStatus(status_);
    s.status = status_;
    return s;
  }
  const absl::Time t0 = absl::Now();
  Signal(SIGTERM);
  while (!Reap(false) && absl::Now() - t0 < grace) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  s.seconds = absl::ToDoubleSeconds(absl::Now() - t0);
  if (reaped_) {
    s.exited_in_time = true;
  } else {
    Signal(SIGKILL);
    Reap(true);
  }
  s.how = DescribeWaitStatus(status_);
  s.status = status_;
  return s;
}

std::int64_t Daemon::StatusKib(const std::string& field) const {
  std::ifstream in(absl::StrCat("/proc/", pid_, "/status"));
  std::string line;
  while (std::getline(in, line)) {
    absl::string_view v(line);
    if (absl::ConsumePrefix(&v, field + ":")) {
      v = absl::StripAsciiWhitespace(v);
      absl::ConsumeSuffix(&v, "kB");
      std::int64_t kib = 0;
      if (absl::SimpleAtoi(absl::StripAsciiWhitespace(v), &kib)) return kib;
    }
  }
  return -1;
}

double Daemon::CpuSeconds() const {
  const std::string stat = ReadAll(absl::StrCat("/proc/", pid_, "/stat"));
  // Fields after the ")" that closes the command name: state is field 3, utime 14, stime 15.
  const std::size_t close = stat.rfind(')');
  if (close == std::string::npos) return -1;
  std::vector<std::string> f = absl::StrSplit(stat.substr(close + 2), ' ');
  if (f.size() < 13) return -1;
  std::int64_t ut = 0, st = 0;
  if (!absl::SimpleAtoi(f[11], &ut) || !absl::SimpleAtoi(f[12], &st)) return -1;
  return static_cast<double>(ut + st) / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

std::vector<std::string> Daemon::OpenFiles() const {
  std::vector<std::string> out;
  const std::string dir = absl::StrCat("/proc/", pid_, "/fd");
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    std::error_code ec2;
    const fs::path target = fs::read_symlink(e.path(), ec2);
    if (!ec2) out.push_back(target.string());
  }
  return out;
}

std::string Daemon::Log() const { return ReadAll(spec_.log_path); }

std::string Daemon::LogTail(int lines) const {
  std::vector<std::string> all = absl::StrSplit(Log(), '\n');
  const std::size_t from = all.size() > static_cast<std::size_t>(lines) + 1
                               ? all.size() - static_cast<std::size_t>(lines) - 1
                               : 0;
  std::string out;
  for (std::size_t i = from; i < all.size(); ++i) absl::StrAppend(&out, all[i], "\n");
  return out;
}

const std::string& HelpOf(const std::string& program) {
  static std::mutex mu;
  static std::map<std::string, std::string>* cache = new std::map<std::string, std::string>();
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache->find(program);
  if (it != cache->end()) return it->second;
  std::string out;
  if (FILE* p = ::popen((program + " --help 2>&1").c_str(), "r")) {
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    ::pclose(p);
  }
  return (*cache)[program] = out;
}

bool HasFlag(const std::string& program, const std::string& flag) {
  const std::string& help = HelpOf(program);
  const std::string want = "--" + flag;
  for (absl::string_view line : absl::StrSplit(help, '\n')) {
    line = absl::StripLeadingAsciiWhitespace(line);
    if (absl::StartsWith(line, want) && (line.size() == want.size() || line[want.size()] == ' ')) {
      return true;
    }
  }
  return false;
}

}  // namespace inkcell::attack
