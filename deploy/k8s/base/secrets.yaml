# The cell's TLS material and tokens, in the layout every image reads (docker/Dockerfile) and
# deploy/compose.yaml mounts: /secrets/tls/{ca.pem,server.pem,server.key,client.pem,client.key},
# /secrets/tokens/{tokens.txt,peer.token}. Empty here, never committed: the plant's secret
# management fills them, e.g.
#   kubectl -n inkcell-cell-1 create secret generic inkcell-tls --from-file=ca.pem \
#     --from-file=server.pem --from-file=server.key --from-file=client.pem --from-file=client.key \
#     --dry-run=client -o yaml | kubectl apply -f -
# The server certificate's subjectAltName: scan, planning, motion, inspection, job (the
# Services the job service calls), localhost (the exec probes, inkcell-health-probe), and the
# names the MES uses. tokens.txt: 'ROLE TOKEN [NAME]' lines (mes/operator/admin/plant); peer.token:
# the token the job service sends its peers.
apiVersion: v1
kind: Secret
metadata:
  name: inkcell-tls
type: Opaque
stringData:
  ca.pem: ""
  server.pem: ""
  server.key: ""
  client.pem: ""
  client.key: ""
---
apiVersion: v1
kind: Secret
metadata:
  name: inkcell-tokens
type: Opaque
stringData:
  tokens.txt: ""
  peer.token: ""
