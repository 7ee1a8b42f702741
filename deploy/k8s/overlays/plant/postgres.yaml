apiVersion: v1
kind: Namespace
metadata:
  name: inkcell-plant
  labels:
    app.kubernetes.io/part-of: inkcell
---
# The plant's PostgreSQL server (set externalName to its DNS name).
apiVersion: v1
kind: Service
metadata:
  name: postgres
  namespace: inkcell-plant
  labels:
    app.kubernetes.io/part-of: inkcell
spec:
  type: ExternalName
  externalName: postgres.plant.example
  ports:
    - name: postgresql
      port: 5432
