# Cell 2 of the plant: the base in namespace inkcell-cell-2, its motion pod on the node
# labelled inkcell.io/cell=cell-2 (the one wired to this cell's drives), its job service on the
# plant's PostgreSQL as --cell=cell-2. A new cell: copy this directory, change the number.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: inkcell-cell-2
resources:
  - ../../base
  - namespace.yaml
components:
  - ../../components/plant
patches:
  - target: {kind: Deployment, name: job}
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --cell=cell-2
  - target: {kind: Deployment, name: motion}
    patch: |-
      - op: add
        path: /spec/template/spec/nodeSelector/inkcell.io~1cell
        value: cell-2
