#!/usr/bin/python3
"""The container test's MES client (tests/container_test.sh): talks to the job service in its
container over mutual TLS with a bearer token, with Debian's python3-grpcio and the modules of
tools/gen_python_protos.sh.

  job_client.py --target 127.0.0.1:7005 --tls DIR --token-file F create BALL_ID SCAN_PATH
      -> prints the job id
  job_client.py ... wait JOB_ID STATE[,STATE...] [--timeout-s S]
      -> follows the job with GetJob, printing each state it sees with the seconds since the
         start; exit 0 when it reaches one of STATEs, 1 when it rests elsewhere or times out;
         the last line is the job as JSON (state, reason, metrics, feedback_csv_path)
  job_client.py ... forbidden
      -> a CreateJob without a token must be UNAUTHENTICATED (exit 0 when it is)
DIR holds ca.pem, client.pem and client.key (the test's secrets/tls).
"""
import argparse
import json
import sys
import time

import grpc
from google.protobuf import json_format
from inkcell.v1 import common_pb2, job_pb2, job_pb2_grpc

RESTING = {job_pb2.JOB_STATE_PASSED, job_pb2.JOB_STATE_REJECTED, job_pb2.JOB_STATE_FAILED,
           job_pb2.JOB_STATE_CANCELLED, job_pb2.JOB_STATE_IN_DOUBT}


def channel(args, token=True):
    read = lambda name: open(f"{args.tls}/{name}", "rb").read()
    creds = grpc.ssl_channel_credentials(root_certificates=read("ca.pem"),
                                         private_key=read("client.key"),
                                         certificate_chain=read("client.pem"))
    if token:
        tok = open(args.token_file).read().strip()
        creds = grpc.composite_channel_credentials(creds, grpc.access_token_call_credentials(tok))
    return grpc.secure_channel(args.target, creds,
                               options=[("grpc.ssl_target_name_override", "job")])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--target", required=True)
    ap.add_argument("--tls", required=True)
    ap.add_argument("--token-file", required=True)
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("create")
    c.add_argument("ball_id")
    c.add_argument("scan_path")
    w = sub.add_parser("wait")
    w.add_argument("job_id")
    w.add_argument("states")
    w.add_argument("--timeout-s", type=float, default=120)
    sub.add_parser("forbidden")
    args = ap.parse_args()

    if args.cmd == "forbidden":
        stub = job_pb2_grpc.JobServiceStub(channel(args, token=False))
        try:
            stub.CreateJob(job_pb2.CreateJobRequest(request_id="no-token", ball_id="x",
                                                    scan_path="x.ply"), timeout=10)
        except grpc.RpcError as e:
            print(f"CreateJob without a token: {e.code().name}: {e.details()}")
            return 0 if e.code() == grpc.StatusCode.UNAUTHENTICATED else 1
        print("CreateJob without a token was accepted")
        return 1

    stub = job_pb2_grpc.JobServiceStub(channel(args))
    if args.cmd == "create":
        r = stub.CreateJob(job_pb2.CreateJobRequest(
            request_id="ctest-" + args.ball_id, ball_id=args.ball_id, recipe="size5",
            scan_path=args.scan_path, units=common_pb2.UNITS_MILLIMETRES), timeout=30)
        print(r.job.job_id)
        return 0

    want = {job_pb2.JobState.Value("JOB_STATE_" + s.upper()) for s in args.states.split(",")}
    t0 = time.monotonic()
    last = None
    while True:
        job = stub.GetJob(job_pb2.GetJobRequest(job_id=args.job_id), timeout=10)
        if job.state != last:
            print(f"  {time.monotonic() - t0:6.1f} s  {job_pb2.JobState.Name(job.state)}"
                  f"{'  (' + job.reason + ')' if job.reason else ''}", flush=True)
            last = job.state
        done = job.state in want
        if done or job.state in RESTING or time.monotonic() - t0 > args.timeout_s:
            print(json.dumps(json_format.MessageToDict(job, preserving_proto_field_name=True)))
            if not done and job.state not in RESTING:
                print(f"timed out after {args.timeout_s:.0f} s", file=sys.stderr)
            return 0 if done else 1
        time.sleep(0.2)


if __name__ == "__main__":
    sys.exit(main())
