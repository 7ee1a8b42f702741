#include "sim/cell/child_process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <deque>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace inkcell::cell {

std::string TailOfFile(const std::string& path, int lines) {
  std::ifstream in(path);
  std::deque<std::string> last;
  std::string line;
  while (std::getline(in, line)) {
    last.push_back(line);
    if (static_cast<int>(last.size()) > lines) last.pop_front();
  }
  return absl::StrJoin(last, "\n");
}

absl::StatusOr<std::unique_ptr<ChildProcess>> ChildProcess::Spawn(
    const std::vector<std::string>& argv, const std::string& log_path,
    const std::string& ready_prefix, absl::Duration timeout) {
  if (argv.empty()) return absl::InvalidArgumentError("argv: empty");
  const int log_fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log_fd < 0) {
    return absl::PermissionDeniedError(
        absl::StrCat("cannot open log ", log_path, ": ", std::strerror(errno)));
  }
  int out[2];
  if (::pipe2(out, O_CLOEXEC) != 0) {
    ::close(log_fd);
    return absl::ResourceExhaustedError(absl::StrCat("pipe: ", std::strerror(errno)));
  }
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(log_fd);
    ::close(out[0]);
    ::close(out[1]);
    return absl::ResourceExhaustedError(absl::StrCat("fork: ", std::strerror(errno)));
  }
  if (pid == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    ::dup2(log_fd, STDERR_FILENO);
    // Signals blocked by the parent (the daemons wait for SIGTERM with sigwait) are unblocked.
    sigset_t none;
    sigemptyset(&none);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    // A test killed by its timeout (or a demo by the operator) takes its daemons with it.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);  // the parent died before prctl
    ::execv(args[0], args.data());
    std::fprintf(stderr, "exec %s: %s\n", args[0], std::strerror(errno));
    ::_exit(127);
  }
  ::close(out[1]);
  std::unique_ptr<ChildProcess> child(new ChildProcess());
  child->pid_ = pid;
  child->name_ = argv[0].substr(argv[0].find_last_of('/') + 1);
  // Read stdout until the ready line; then hand the rest of stdout to a thread that copies it
  // into the log.
  std::string buf;
  const absl::Time deadline = absl::Now() + timeout;
  bool ready = false;
  while (!ready) {
    const absl::Duration left = deadline - absl::Now();
    if (left <= absl::ZeroDuration()) break;
    pollfd p{out[0], POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(absl::ToInt64Milliseconds(left)) + 1);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    char tmp[4096];
    const ssize_t n = ::read(out[0], tmp, sizeof(tmp));
    if (n <= 0) break;  // the child closed stdout: it exited
    buf.append(tmp, static_cast<std::size_t>(n));
    std::size_t nl;
    while ((nl = buf.find('\n')) != std::string::npos) {
      std::string line = buf.substr(0, nl);
      buf.erase(0, nl + 1);
      if (::write(log_fd, (line + "\n").data(), line.size() + 1) < 0) {
        // The log is best effort.
      }
      if (line.rfind(ready_prefix, 0) == 0) {
        child->ready_line_ = line;
        ready = true;
        break;
      }
    }
  }
  const int read_fd = out[0];
  std::thread([read_fd, log_fd] {
    char tmp[4096];
    ssize_t n;
    while ((n = ::read(read_fd, tmp, sizeof(tmp))) > 0) {
      if (::write(log_fd, tmp, static_cast<std::size_t>(n)) < 0) break;
    }
    ::close(read_fd);
    ::close(log_fd);
  }).detach();
  if (!ready) {
    child->Terminate(absl::Seconds(2));
    return absl::UnavailableError(absl::StrCat(child->name_, " did not start (see ", log_path,
                                               "):\n", TailOfFile(log_path, 8)));
  }
  return child;
}

ChildProcess::~ChildProcess() { Terminate(absl::Seconds(10)); }

void ChildProcess::Signal(int sig) {
  if (!reaped_ && pid_ > 0) ::kill(pid_, sig);
}

absl::StatusOr<int> ChildProcess::Wait(absl::Duration timeout) {
  if (reaped_) return -1;
  const absl::Time deadline = absl::Now() + timeout;
  while (true) {
    int status = 0;
    const pid_t r = ::waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      reaped_ = true;
      return status;
    }
    if (r < 0 && errno != EINTR) {
      reaped_ = true;
      return -1;
    }
    if (absl::Now() >= deadline) {
      return absl::DeadlineExceededError(absl::StrCat(name_, " still running"));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

int ChildProcess::Terminate(absl::Duration grace) {
  if (reaped_ || pid_ <= 0) return -1;
  ::kill(pid_, SIGTERM);
  absl::StatusOr<int> s = Wait(grace);
  if (s.ok()) return *s;
  ::kill(pid_, SIGKILL);
  s = Wait(absl::Seconds(5));
  return s.ok() ? *s : -1;
}

}  // namespace inkcell::cell
