# The cell's data volume, shared by its five pods on the cell's node (ReadWriteOnce: they all
# run beside the motion pod): scans, plans, trajectories and feedback, the camera's images, and
# the SQLite job store of a cell on its own.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cell-data
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 20Gi
