#!/usr/bin/python3
"""A Python MES client of the whole cell, built from the same protos with Debian's python3-grpcio:
creates one job per ball on the job service, follows them with GetJob until each rests, replays
every CreateJob (same request id: the same job, created=False), lists the jobs, watches the first
one's state changes from the beginning (WatchJob, a server stream) and checks a documented error.
Prints progress, then one JSON line with what it saw; exit 0 when every call worked.

  tools/gen_python_protos.sh /tmp/py
  PYTHONPATH=/tmp/py /usr/bin/python3 tests/python/cell_client.py --target 127.0.0.1:7005 \
      --ball b1=/data/b1.ply --ball b2=/data/b2.ply
"""
import argparse
import json
import sys
import time

import grpc
from grpc_health_v1 import health_pb2, health_pb2_grpc
from inkcell.v1 import common_pb2, job_pb2, job_pb2_grpc

RESTING = {job_pb2.JOB_STATE_PASSED, job_pb2.JOB_STATE_REJECTED, job_pb2.JOB_STATE_FAILED,
           job_pb2.JOB_STATE_CANCELLED, job_pb2.JOB_STATE_IN_DOUBT}


def state_name(s):
    return job_pb2.JobState.Name(s)


def create_request(ball_id, path):
    return job_pb2.CreateJobRequest(request_id="py-" + ball_id, ball_id=ball_id, recipe="size5",
                                    scan_path=path, units=common_pb2.UNITS_MILLIMETRES)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--target", required=True, help="the job service, HOST:PORT")
    ap.add_argument("--ball", action="append", required=True, help="BALL_ID=SCAN_PATH")
    ap.add_argument("--timeout-s", type=float, default=600)
    args = ap.parse_args()
    balls = [b.split("=", 1) for b in args.ball]

    channel = grpc.insecure_channel(args.target)
    health = health_pb2_grpc.HealthStub(channel)
    r = health.Check(health_pb2.HealthCheckRequest(service="inkcell.v1.JobService"), timeout=10)
    if r.status != health_pb2.HealthCheckResponse.SERVING:
        print(json.dumps({"error": "job service not serving"}))
        return 1
    jobs = job_pb2_grpc.JobServiceStub(channel)

    t0 = time.monotonic()
    ids = []
    for ball_id, path in balls:
        resp = jobs.CreateJob(create_request(ball_id, path), timeout=10)
        if not resp.created:
            print(json.dumps({"error": "job of %s was not created" % ball_id}))
            return 1
        ids.append(resp.job.job_id)
        print("  py: submitted %s as %s" % (ball_id, resp.job.job_id), flush=True)

    # Replays: the same job every time, nothing new.
    replays_same = True
    for (ball_id, path), job_id in zip(balls, ids):
        resp = jobs.CreateJob(create_request(ball_id, path), timeout=10)
        replays_same = replays_same and resp.job.job_id == job_id and not resp.created

    last = {}
    while time.monotonic() - t0 < args.timeout_s:
        for job_id in ids:
            j = jobs.GetJob(job_pb2.GetJobRequest(job_id=job_id), timeout=5)
            if job_id not in last or last[job_id].state != j.state:
                print("  py [%6.1f s] %s %s" % (time.monotonic() - t0, j.ball_id,
                                                 state_name(j.state)), flush=True)
            last[job_id] = j
        if all(j.state in RESTING for j in last.values()):
            break
        time.sleep(0.2)

    listed = jobs.ListJobs(job_pb2.ListJobsRequest(page_size=1000), timeout=10)
    watch_states = []
    stream = jobs.WatchJob(job_pb2.WatchJobRequest(job_id=ids[0]), timeout=30)
    for event in stream:  # ends when the job is terminal
        watch_states.append(state_name(event.to))

    # A documented error: a CreateJob without units.
    code = "OK"
    try:
        bad = create_request("py-bad", balls[0][1])
        bad.units = common_pb2.UNITS_UNSPECIFIED
        jobs.CreateJob(bad, timeout=10)
    except grpc.RpcError as e:
        code = e.code().name

    report = {
        "jobs": [{"ball_id": j.ball_id, "job_id": j.job_id, "state": state_name(j.state),
                  "coverage": j.metrics.coverage, "overflow_of_ink": j.metrics.overflow_of_ink,
                  "curves": j.metrics.curves, "cycle_time_s": j.metrics.cycle_time_s,
                  "fit_rms_mm": j.metrics.fit_rms_mm} for j in (last[i] for i in ids)],
        "replays_same_job": replays_same,
        "listed": len(listed.jobs),
        "watch_states": watch_states,
        "error_code": code,
        "seconds": round(time.monotonic() - t0, 1),
    }
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
