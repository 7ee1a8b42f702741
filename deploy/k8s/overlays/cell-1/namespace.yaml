apiVersion: v1
kind: Namespace
metadata:
  name: inkcell-cell-1
  labels:
    app.kubernetes.io/part-of: inkcell
    inkcell.io/cell: cell-1
