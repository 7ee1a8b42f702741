// The flags every inkcell daemon shares, as Abseil flags: --listen, --tls-cert, --tls-key,
// --tls-ca, --tokens, --max-receive-bytes, --max-send-bytes, --workers, --queue, --stuck-after,
// --metrics-listen, --shutdown-deadline, --shutdown-grace, --log-format; and the
// rpc::ServerOptions they make
// (server_options.h, whose Validate() judges them). rpc::Daemon (daemon_main.h) uses these; a
// daemon's main needs them only through it.
//
//   inkcell::rpc::ServerOptions defaults;
//   defaults.listen = "127.0.0.1:7004";                // this daemon's default
//   inkcell::rpc::SetServerFlagDefaults(defaults);     // before parsing
//   inkcell::CommandLine cl("inkcell-inspectd", "...");
//   inkcell::rpc::TakeServerFlags(cl);
//   ... cl.Parse(argc, argv) ...
//   inkcell::rpc::ServerOptions options = inkcell::rpc::ServerOptionsFromFlags(defaults);
#pragma once

#include "absl/status/status.h"
#include "common/command_line.h"
#include "common/rpc/server_options.h"

namespace inkcell::rpc {

/// Sets the shared flags to `defaults` (a daemon's own defaults; the command line overrides them
/// and --help shows them).
void SetServerFlagDefaults(const ServerOptions& defaults);

/// Takes the shared flags on `command_line`.
void TakeServerFlags(CommandLine& command_line);

/// `base` with every field the shared flags set replaced by the flag's value (the keepalive
/// settings have no flag and stay `base`'s).
ServerOptions ServerOptionsFromFlags(ServerOptions base);

/// Sets the log format from --log-format (log.h); INVALID_ARGUMENT for a value that is neither
/// text nor json.
absl::Status ApplyLogFlags();

}  // namespace inkcell::rpc
