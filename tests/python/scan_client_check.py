#!/usr/bin/python3
"""A Python client of the scan service, built from the same protos with Debian's python3-grpcio:
checks health, uploads a scan in chunks with its SHA-256, processes it by scan_id and by file_path,
and checks a documented error. Prints one JSON line with what it saw; exit 0 when all is well.

  tools/gen_python_protos.sh /tmp/py
  PYTHONPATH=/tmp/py /usr/bin/python3 tests/python/scan_client_check.py \
      --target 127.0.0.1:7001 --xyz scan.bin --file scan.ply
"""
import argparse
import hashlib
import json
import sys

import grpc
from grpc_health_v1 import health_pb2, health_pb2_grpc
from inkcell.v1 import common_pb2, scan_pb2, scan_pb2_grpc

CHUNK = 1 << 20  # the API's chunk limit


def upload_requests(scan_id, data):
    yield scan_pb2.UploadScanRequest(header=scan_pb2.ScanHeader(
        scan_id=scan_id, ball_id="py-ball", point_count=len(data) // 12,
        layout=common_pb2.CLOUD_LAYOUT_XYZ_F32_LE, units=common_pb2.UNITS_MILLIMETRES,
        total_bytes=len(data), sha256_hex=hashlib.sha256(data).hexdigest()))
    for off in range(0, len(data), CHUNK):
        yield scan_pb2.UploadScanRequest(chunk=data[off:off + CHUNK])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--target", required=True)
    ap.add_argument("--xyz", required=True, help="little-endian float32 xyz points (mm)")
    ap.add_argument("--file", required=True, help="the same scan as a PLY the server can read")
    args = ap.parse_args()

    channel = grpc.insecure_channel(args.target)
    health = health_pb2_grpc.HealthStub(channel)
    statuses = {}
    for service in ("", "inkcell.v1.ScanService"):
        r = health.Check(health_pb2.HealthCheckRequest(service=service), timeout=10)
        statuses[service] = health_pb2.HealthCheckResponse.ServingStatus.Name(r.status)
    if any(s != "SERVING" for s in statuses.values()):
        print(json.dumps({"error": "not serving", "health": statuses}))
        return 1

    scan = scan_pb2_grpc.ScanServiceStub(channel)
    with open(args.xyz, "rb") as f:
        data = f.read()
    up = scan.UploadScan(upload_requests("py-scan", data), timeout=60)
    by_id = scan.ProcessScan(scan_pb2.ProcessScanRequest(scan_id="py-scan", ball_id="py-ball"),
                             timeout=120)
    by_file = scan.ProcessScan(scan_pb2.ProcessScanRequest(
        file_path=args.file, units=common_pb2.UNITS_AUTO), timeout=120)

    # A documented error: a file source without units.
    code, message = "OK", ""
    try:
        scan.ProcessScan(scan_pb2.ProcessScanRequest(file_path=args.file), timeout=30)
    except grpc.RpcError as e:
        code, message = e.code().name, e.details()

    print(json.dumps({
        "health": statuses,
        "uploaded_points": up.points,
        "scan_result_id": by_id.scan_result_id,
        "radius_mm": by_id.sphere.radius_mm,
        "center_mm": [by_id.sphere.center_mm.x, by_id.sphere.center_mm.y,
                      by_id.sphere.center_mm.z],
        "file_radius_mm": by_file.sphere.radius_mm,
        "units_used": common_pb2.Units.Name(by_file.units_used),
        "error_code": code,
        "error_message": message,
    }))
    ok = (up.points == len(data) // 12 and by_id.scan_result_id.startswith("sr-")
          and abs(by_id.sphere.radius_mm - by_file.sphere.radius_mm) < 1e-6
          and code == "INVALID_ARGUMENT" and message.startswith("units: UNITS_UNSPECIFIED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
