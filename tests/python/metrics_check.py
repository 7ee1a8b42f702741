#!/usr/bin/python3
"""Checks Prometheus text exposition files (format 0.0.4) with an independent parser.

Each FILE is parsed by python3-prometheus-client's text parser (prometheus_client.parser), which
raises on malformed lines, bad escapes or numbers. On top of what it accepts, the rules of the
format a lenient parser does not enforce: every family has exactly one HELP and one TYPE line
before its samples, no sample series appears twice, and every histogram's buckets are cumulative
(non-decreasing in le), end in le="+Inf", and that bucket equals _count.

    metrics_check.py FILE... -> one JSON object per file on stdout:
        {"file": ..., "families": N, "samples": M, "values": {"name{a=\"x\"}": value, ...}}
    exit 0 when every file passes, 1 with the reason on stderr otherwise, 77 without the parser.
"""
import json
import math
import re
import sys

try:
    from prometheus_client.parser import text_string_to_metric_families
except ImportError:
    print("metrics_check: python3-prometheus-client is not installed (tools/deps.sh)", file=sys.stderr)
    sys.exit(77)


def fail(path, why):
    print(f"metrics_check: {path}: {why}", file=sys.stderr)
    sys.exit(1)


def series_key(name, labels):
    inner = ",".join(f'{k}="{labels[k]}"' for k in sorted(labels))
    return f"{name}{{{inner}}}" if inner else name


def check(path):
    with open(path, encoding="utf-8") as f:
        text = f.read()
    # The header rules, from the raw lines.
    helps, types = {}, {}
    for n, line in enumerate(text.splitlines(), 1):
        m = re.match(r"# (HELP|TYPE) (\S+)", line)
        if m:
            table = helps if m.group(1) == "HELP" else types
            if m.group(2) in table:
                fail(path, f"line {n}: second {m.group(1)} for {m.group(2)}")
            table[m.group(2)] = n
    if set(helps) != set(types):
        fail(path, f"HELP without TYPE or the reverse: {sorted(set(helps) ^ set(types))}")
    try:
        families = list(text_string_to_metric_families(text))
    except Exception as e:  # the parser's own refusal
        fail(path, f"does not parse: {e}")
    values, samples = {}, 0
    for fam in families:
        if fam.type == "untyped":
            fail(path, f"{fam.name}: no TYPE")
        buckets = {}
        for s in fam.samples:
            samples += 1
            key = series_key(s.name, s.labels)
            if key in values:
                fail(path, f"series {key} appears twice")
            values[key] = s.value
            if fam.type == "histogram" and s.name.endswith("_bucket"):
                rest = {k: v for k, v in s.labels.items() if k != "le"}
                buckets.setdefault(series_key(fam.name, rest), []).append(
                    (float(s.labels["le"]), s.value))
        for key, bs in buckets.items():
            les = [le for le, _ in bs]
            if les != sorted(les) or not math.isinf(les[-1]):
                fail(path, f"{key}: buckets not in increasing le order ending in +Inf")
            counts = [c for _, c in bs]
            if counts != sorted(counts):
                fail(path, f"{key}: bucket counts not cumulative")
            count_key = key.replace(fam.name, fam.name + "_count", 1)
            if values.get(count_key) != counts[-1]:
                fail(path, f"{key}: +Inf bucket {counts[-1]} != _count {values.get(count_key)}")
    print(json.dumps({"file": path, "families": len(families), "samples": samples,
                      "values": values}))


def main():
    if len(sys.argv) < 2:
        print("usage: metrics_check.py FILE...", file=sys.stderr)
        sys.exit(2)
    for path in sys.argv[1:]:
        check(path)


if __name__ == "__main__":
    main()
