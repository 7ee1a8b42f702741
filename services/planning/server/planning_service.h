// inkcell.v1.PlanningService over gRPC (callback API): PlanPath runs the planning stage on the
// server's bounded worker pool (plan_store.h does the work; this file translates protos).
//
//   auto planning = inkcell::planning_server::MakePlanningService(store, &(*server)->pool());
//   (*server)->AddService(*std::move(planning), inkcell::planning_server::kPlanningServiceName,
//                         inkcell::planning_server::PlanningServiceRoles());
#pragma once

#include <memory>

#include "absl/status/statusor.h"
#include "common/rpc/auth.h"
#include "common/rpc/worker_pool.h"
#include "grpcpp/impl/service_type.h"
#include "services/planning/server/plan_store.h"

namespace inkcell::planning_server {

/// The proto service name, for health.
inline constexpr char kPlanningServiceName[] = "inkcell.v1.PlanningService";

/// With tokens on: operator and admin (the job service and engineering use).
rpc::MethodRoles PlanningServiceRoles();

/// Prepares DIR/plans and makes the service. `pool` must outlive it.
absl::StatusOr<std::unique_ptr<grpc::Service>> MakePlanningService(const PlanStoreOptions& options,
                                                                   rpc::WorkerPool* pool);

}  // namespace inkcell::planning_server
