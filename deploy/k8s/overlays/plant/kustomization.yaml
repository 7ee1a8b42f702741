# The plant: every cell (one namespace each) and the PostgreSQL their job services share,
# reached as postgres.inkcell-plant (an ExternalName Service: the plant's database server,
# migrated by the job services themselves at start, under a lock). Render:
#   kubectl kustomize deploy/k8s/overlays/plant
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../cell-1
  - ../cell-2
  - postgres.yaml
