# The scan service: uploads and scan processing; results in /data/scan on the cell's volume.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: scan
  labels:
    app.kubernetes.io/name: inkcell-scand
    app.kubernetes.io/component: scan
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-scand
      app.kubernetes.io/component: scan
  template:
    metadata:
      labels:
        app.kubernetes.io/name: inkcell-scand
        app.kubernetes.io/component: scan
    spec:
      automountServiceAccountToken: false
      securityContext:
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # The cell's volume is ReadWriteOnce on the cell's node: every pod of the cell runs
      # beside its motion pod.
      affinity:
        podAffinity:
          requiredDuringSchedulingIgnoredDuringExecution:
            - labelSelector:
                matchLabels:
                  app.kubernetes.io/component: motion
              topologyKey: kubernetes.io/hostname
      # A new volume is empty: the directories the daemons expect beneath /data (the images
      # have them, a PersistentVolume does not).
      initContainers:
        - name: data-dirs
          image: inkcell-scand
          command: [/bin/mkdir, -p, /data/scan/files, /data/planning, /data/motion, /data/camera]
          resources:
            requests: {cpu: 10m, memory: 16Mi}
            limits: {cpu: 100m, memory: 64Mi}
          securityContext:
            runAsNonRoot: true
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: [ALL]
          volumeMounts:
            - {name: data, mountPath: /data}
      containers:
        - name: scan
          image: inkcell-scand
          args:
            - --listen=0.0.0.0:7001
            - --data-dir=/data/scan
            - --file-root=/data/scan/files
            - "--retention=uploads:days=1,bytes=1G,lease_hours=1;scans:days=7,bytes=1G,lease_hours=1"
            - --tls-cert=/secrets/tls/server.pem
            - --tls-key=/secrets/tls/server.key
            - --tls-ca=/secrets/tls/ca.pem
            - --tokens=/secrets/tokens/tokens.txt
          ports:
            - name: grpc
              containerPort: 7001
          startupProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7001,
                        --service=inkcell.v1.ScanService]
            periodSeconds: 2
            timeoutSeconds: 5
            failureThreshold: 30
          readinessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7001,
                        --service=inkcell.v1.ScanService]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7001,
                        --service=inkcell.v1.ScanService]
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests: {cpu: 250m, memory: 256Mi}
            limits: {memory: 2Gi}
          securityContext:
            runAsNonRoot: true
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: [ALL]
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: tls, mountPath: /secrets/tls, readOnly: true}
            - {name: tokens, mountPath: /secrets/tokens, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: cell-data
        - name: tls
          secret:
            secretName: inkcell-tls
            defaultMode: 0440
        - name: tokens
          secret:
            secretName: inkcell-tokens
            defaultMode: 0440
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: scan
  labels:
    app.kubernetes.io/name: inkcell-scand
    app.kubernetes.io/component: scan
spec:
  selector:
    app.kubernetes.io/name: inkcell-scand
    app.kubernetes.io/component: scan
  ports:
    - name: grpc
      port: 7001
      targetPort: grpc
      appProtocol: grpc
---
# One replica; a drain may move it.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: scan
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-scand
      app.kubernetes.io/component: scan
