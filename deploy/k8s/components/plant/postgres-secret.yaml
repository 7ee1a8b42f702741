# The job service's PostgreSQL password (role inkcell); empty here, never committed.
apiVersion: v1
kind: Secret
metadata:
  name: inkcell-postgres
type: Opaque
stringData:
  password: ""
