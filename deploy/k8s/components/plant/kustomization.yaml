# What every cell of a plant shares: the job store is the plant's PostgreSQL (one database,
# each cell's job service seeing its own --cell's jobs; the cell overlays add --cell=NAME) and
# the images come from the plant's registry. The password reaches libpq as PGPASSWORD from the
# Secret inkcell-postgres (filled by the plant's secret management, like inkcell-tls), never on
# the command line; the connection is TLS, verified against the plant CA.
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
resources:
  - postgres-secret.yaml
images:
  - {name: inkcell-scand, newName: registry.plant.example/inkcell/inkcell-scand, newTag: "0.1.0"}
  - {name: inkcell-pland, newName: registry.plant.example/inkcell/inkcell-pland, newTag: "0.1.0"}
  - {name: inkcell-motiond, newName: registry.plant.example/inkcell/inkcell-motiond, newTag: "0.1.0"}
  - {name: inkcell-inspectd, newName: registry.plant.example/inkcell/inkcell-inspectd, newTag: "0.1.0"}
  - {name: inkcell-jobd, newName: registry.plant.example/inkcell/inkcell-jobd, newTag: "0.1.0"}
patches:
  - target: {kind: Deployment, name: job}
    patch: |-
      - op: test
        path: /spec/template/spec/containers/0/args/1
        value: --store=/data/jobs.db
      - op: replace
        path: /spec/template/spec/containers/0/args/1
        value: --store=postgresql://inkcell@postgres.inkcell-plant.svc.cluster.local:5432/inkcell?sslmode=verify-full&sslrootcert=/secrets/tls/ca.pem
      - op: add
        path: /spec/template/spec/containers/0/env
        value:
          - name: PGPASSWORD
            valueFrom:
              secretKeyRef: {name: inkcell-postgres, key: password}
