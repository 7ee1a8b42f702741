# One inkcell cell: the five daemons (Deployments, Services, PodDisruptionBudgets), their TLS
# and token Secrets and the cell's data volume. Render: kubectl kustomize deploy/k8s/base.
# Plant overlays (several cells, one PostgreSQL): deploy/k8s/overlays/. Images: the runtime
# stages of docker/Dockerfile (tools/images.sh); set the registry and tag with `images:` in an
# overlay. tests/k8s_manifests_test.sh checks every rendering against the daemons' --help.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: inkcell
    includeSelectors: false
    includeTemplates: true
resources:
  - secrets.yaml
  - data.yaml
  - scan.yaml
  - planning.yaml
  - motion.yaml
  - inspection.yaml
  - job.yaml
