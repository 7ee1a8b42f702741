#!/usr/bin/python3
"""Checks rendered kustomize output of deploy/k8s (tests/k8s_manifests_test.sh).

  k8s_manifests_check.py --help-dir DIR NAME=RENDERED.yaml...
DIR holds BINARY.help: each daemon's and inkcell-health-probe's --help. NAME is base,
overlays/cell-1, overlays/plant, ...  Prints what it checked; exit 1 listing every failure.
"""
import argparse
import re
import sys

import yaml

API = {"Deployment": "apps/v1", "Service": "v1", "PodDisruptionBudget": "policy/v1",
       "Secret": "v1", "PersistentVolumeClaim": "v1", "Namespace": "v1"}
# component -> (image, port, grpc service name)
DAEMONS = {"scan": ("inkcell-scand", 7001, "inkcell.v1.ScanService"),
           "planning": ("inkcell-pland", 7002, "inkcell.v1.PlanningService"),
           "motion": ("inkcell-motiond", 7003, "inkcell.v1.MotionService"),
           "inspection": ("inkcell-inspectd", 7004, "inkcell.v1.InspectionService"),
           "job": ("inkcell-jobd", 7005, "inkcell.v1.JobService")}
SECRET_KEYS = {"inkcell-tls": {"ca.pem", "server.pem", "server.key", "client.pem", "client.key"},
               "inkcell-tokens": {"tokens.txt", "peer.token"}}

errors = []


def check(cond, what):
    if not cond:
        errors.append(what)
    return cond


def flags_of(help_text):
    return set(re.findall(r"^  (--[a-z][a-z0-9-]*)", help_text, re.M))


def flag_name(arg):
    return arg.split("=", 1)[0]


def image_base(image):
    return image.rsplit("/", 1)[-1].split(":", 1)[0].split("@", 1)[0]


def check_render(name, docs, helps):
    where = lambda o: f"{name}: {o.get('kind')}/{o.get('metadata', {}).get('namespace', '-')}/" \
                      f"{o.get('metadata', {}).get('name')}"
    for o in docs:
        check(o.get("kind") in API, f"{where(o)}: unexpected kind")
        check(o.get("apiVersion") == API.get(o.get("kind")), f"{where(o)}: apiVersion {o.get('apiVersion')}")
        check(bool(o.get("metadata", {}).get("name")), f"{where(o)}: no metadata.name")
    namespaces = sorted({o["metadata"].get("namespace", "") for o in docs
                         if o["kind"] == "Deployment"})
    cells = []
    for ns in namespaces:
        objs = [o for o in docs if o["metadata"].get("namespace", "") == ns]
        by = lambda kind: {o["metadata"]["name"]: o for o in objs if o["kind"] == kind}
        deps, svcs, pdbs, secrets = by("Deployment"), by("Service"), by("PodDisruptionBudget"), by("Secret")
        pvcs = by("PersistentVolumeClaim")
        cell = f"{name}[{ns or 'no namespace'}]"
        check(set(deps) == set(DAEMONS), f"{cell}: Deployments {sorted(deps)}")
        for key, want in SECRET_KEYS.items():
            got = set((secrets.get(key, {}).get("stringData") or secrets.get(key, {}).get("data") or {}))
            check(got == want, f"{cell}: Secret {key} keys {sorted(got)}, want {sorted(want)}")
        for comp, (image, port, grpc) in DAEMONS.items():
            d = deps.get(comp)
            if d is None:
                continue
            w = f"{cell} {comp}"
            spec = d["spec"]
            pod = spec["template"]["spec"]
            labels = spec["template"]["metadata"].get("labels", {})
            sel = spec["selector"]["matchLabels"]
            check(all(labels.get(k) == v for k, v in sel.items()), f"{w}: selector does not match the pod")
            check(spec.get("replicas") == 1 and spec.get("strategy", {}).get("type") == "Recreate",
                  f"{w}: one replica, Recreate")
            psec = pod.get("securityContext", {})
            check(psec.get("runAsUser") == 10001 and psec.get("fsGroup") == 10001,
                  f"{w}: runAsUser/fsGroup 10001 (the images' user inkcell)")
            cs = pod["containers"]
            check(len(cs) == 1, f"{w}: one container")
            c = cs[0]
            check(image_base(c["image"]) == image, f"{w}: image {c['image']}, want {image}")
            for ic in pod.get("initContainers", []):
                check(image_base(ic["image"]) == image, f"{w}: init container image {ic['image']}")
                for vm in ic.get("volumeMounts", []):
                    check(vm["name"] in {v["name"] for v in pod.get("volumes", [])},
                          f"{w}: init mount {vm['name']} has no volume")
            args = c.get("args", [])
            known = flags_of(helps[image])
            for a in args:
                check(a.startswith("--") and flag_name(a) in known,
                      f"{w}: {a!r} is not a flag of {image} --help")
            listen = [a for a in args if a.startswith("--listen=")]
            check(listen == [f"--listen=0.0.0.0:{port}"], f"{w}: --listen {listen}")
            ports = c.get("ports", [])
            check([p.get("containerPort") for p in ports] == [port], f"{w}: containerPort {ports}")
            for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
                cmd = c.get(probe, {}).get("exec", {}).get("command", [])
                ok = check(cmd[:1] == ["/usr/local/bin/inkcell-health-probe"], f"{w}: {probe} {cmd}")
                if ok:
                    check(f"--addr=127.0.0.1:{port}" in cmd and f"--service={grpc}" in cmd,
                          f"{w}: {probe} asks {cmd}")
                    for a in cmd[1:]:
                        check(flag_name(a) in flags_of(helps["inkcell-health-probe"]),
                              f"{w}: probe flag {a!r} unknown to inkcell-health-probe")
            # Files the daemon is given lie on a mount, and a Secret has the key.
            mounts = {vm["mountPath"]: vm["name"] for vm in c.get("volumeMounts", [])}
            vols = {v["name"]: v for v in pod.get("volumes", [])}
            for m, vname in mounts.items():
                check(vname in vols, f"{w}: mount {m} names no volume")
            for v in vols.values():
                if "persistentVolumeClaim" in v:
                    check(v["persistentVolumeClaim"]["claimName"] in pvcs,
                          f"{w}: PVC {v['persistentVolumeClaim']['claimName']} not rendered")
            for a in args:
                val = a.split("=", 1)[1] if "=" in a else ""
                if not val.startswith("/secrets/"):
                    continue
                d_, f_ = val.rsplit("/", 1)
                vol = vols.get(mounts.get(d_, ""), {})
                sname = vol.get("secret", {}).get("secretName")
                check(sname in secrets and f_ in SECRET_KEYS.get(sname, ()),
                      f"{w}: {a} is on no Secret key")
            csec = c.get("securityContext", {})
            add = csec.get("capabilities", {}).get("add", [])
            check("ALL" in csec.get("capabilities", {}).get("drop", []), f"{w}: capabilities not dropped")
            res = c.get("resources", {})
            if comp == "motion":
                check(pod.get("hostNetwork") is True, f"{w}: hostNetwork")
                check(pod.get("dnsPolicy") == "ClusterFirstWithHostNet", f"{w}: dnsPolicy")
                check(sorted(add) == ["NET_RAW", "SYS_NICE"], f"{w}: capabilities {add}")
                check(csec.get("allowPrivilegeEscalation") is not False,
                      f"{w}: allowPrivilegeEscalation false would ignore the file capabilities")
                check(bool(pod.get("nodeSelector")), f"{w}: no nodeSelector (the EtherCAT NIC's node)")
                req, lim = res.get("requests", {}), res.get("limits", {})
                check(req == lim and str(req.get("cpu", "")).isdigit() and "memory" in req,
                      f"{w}: not guaranteed with whole CPUs: {res}")
                bus = [a for a in args if a.startswith("--bus=")]
                check(len(bus) == 1 and bus[0].startswith("--bus=raw:"), f"{w}: --bus {bus}")
            else:
                check(not add, f"{w}: capabilities {add} (only motion has any)")
                check(not pod.get("hostNetwork"), f"{w}: hostNetwork")
                check(csec.get("allowPrivilegeEscalation") is False, f"{w}: allowPrivilegeEscalation")
                aff = pod.get("affinity", {}).get("podAffinity", {})
                check(bool(aff), f"{w}: no podAffinity to the cell's motion pod (shared RWO volume)")
            s = svcs.get(comp)
            if check(s is not None, f"{w}: no Service"):
                check(all(labels.get(k) == v for k, v in s["spec"]["selector"].items()),
                      f"{w}: Service selector does not match the pod")
                sp = s["spec"]["ports"]
                check(len(sp) == 1 and sp[0]["port"] == port and sp[0]["targetPort"] in ("grpc", port),
                      f"{w}: Service ports {sp}")
            p = pdbs.get(comp)
            if check(p is not None, f"{w}: no PodDisruptionBudget"):
                check(all(labels.get(k) == v for k, v in p["spec"]["selector"]["matchLabels"].items()),
                      f"{w}: PDB selector does not match the pod")
                if comp in ("motion", "job"):
                    check(p["spec"].get("maxUnavailable") == 0, f"{w}: PDB must forbid evictions")
            if comp == "job":
                peers = {flag_name(a)[2:]: a.split("=", 1)[1] for a in args
                         if flag_name(a) in ("--scan", "--planning", "--motion", "--inspection")}
                for peer, addr in peers.items():
                    host, _, pport = addr.rpartition(":")
                    check(host in svcs and int(pport) == DAEMONS[host][1],
                          f"{w}: --{peer}={addr} is no Service of the cell")
                check(set(peers) == {"scan", "planning", "motion", "inspection"}, f"{w}: peers {peers}")
                store = [a for a in args if a.startswith("--store=")]
                cellarg = [a.split("=", 1)[1] for a in args if a.startswith("--cell=")]
                if store and "postgresql://" in store[0]:
                    check(len(cellarg) == 1, f"{w}: PostgreSQL store without one --cell")
                    env = {e["name"]: e for e in c.get("env", [])}
                    check("PGPASSWORD" in env and "secretKeyRef" in env["PGPASSWORD"].get("valueFrom", {}),
                          f"{w}: PGPASSWORD not from a Secret")
                    check(":" not in store[0].split("://", 1)[1].split("@", 1)[0],
                          f"{w}: a password in the --store URI")
                    cells.append((ns, cellarg[0] if cellarg else None, store[0]))
                else:
                    check(not cellarg, f"{w}: --cell with an SQLite store (refused by inkcell-jobd)")
        print(f"  {cell}: {len(deps)} Deployments, {len(svcs)} Services, {len(pdbs)} PDBs, "
              f"{len(secrets)} Secrets checked")
    if len(cells) > 1:
        names = [c[1] for c in cells]
        check(len(set(names)) == len(names), f"{name}: cells share a --cell name: {names}")
        check(len({c[2] for c in cells}) == 1, f"{name}: cells on different stores: {cells}")
        check(len({c[0] for c in cells}) == len(cells), f"{name}: cells share a namespace")
        print(f"  {name}: {len(cells)} cells ({', '.join(names)}) on one PostgreSQL")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--help-dir", required=True)
    ap.add_argument("renders", nargs="+")
    args = ap.parse_args()
    helps = {}
    for b in [d[0] for d in DAEMONS.values()] + ["inkcell-health-probe"]:
        helps[b] = open(f"{args.help_dir}/{b}.help").read()
        check(len(flags_of(helps[b])) > 5, f"{b} --help lists no flags")
    for r in args.renders:
        name, path = r.split("=", 1)
        docs = [d for d in yaml.safe_load_all(open(path)) if d]
        check_render(name, docs, helps)
    if errors:
        print("FAIL:\n  " + "\n  ".join(errors))
        return 1
    print(f"k8s manifests: {len(args.renders)} renderings pass")
    return 0


if __name__ == "__main__":
    sys.exit(main())
