# The job service: the cell's entry point for the MES; SQLite on the cell's volume here,
# PostgreSQL shared by the plant's cells in the overlays (components/postgres-store).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: job
  labels:
    app.kubernetes.io/name: inkcell-jobd
    app.kubernetes.io/component: job
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-jobd
      app.kubernetes.io/component: job
  template:
    metadata:
      labels:
        app.kubernetes.io/name: inkcell-jobd
        app.kubernetes.io/component: job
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
          image: inkcell-jobd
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
        - name: job
          image: inkcell-jobd
          args:
            - --listen=0.0.0.0:7005
            - --store=/data/jobs.db
            - --camera-dir=/data/camera
            - --scan-root=/data/scan/files
            - "--retention=images:days=7,bytes=3G,lease_hours=1"
            - "--hold-dirs=scans=/data/scan/scans,plans=/data/planning/plans,trajectories=/data/motion/trajectories,executions=/data/motion/executions,images=/data/camera"
            - --scan=scan:7001
            - --planning=planning:7002
            - --motion=motion:7003
            - --inspection=inspection:7004
            - --peer-tls-ca=/secrets/tls/ca.pem
            - --peer-tls-cert=/secrets/tls/client.pem
            - --peer-tls-key=/secrets/tls/client.key
            - --peer-token-file=/secrets/tokens/peer.token
            - --tls-cert=/secrets/tls/server.pem
            - --tls-key=/secrets/tls/server.key
            - --tls-ca=/secrets/tls/ca.pem
            - --tokens=/secrets/tokens/tokens.txt
          ports:
            - name: grpc
              containerPort: 7005
          startupProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7005,
                        --service=inkcell.v1.JobService]
            periodSeconds: 2
            timeoutSeconds: 5
            failureThreshold: 30
          readinessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7005,
                        --service=inkcell.v1.JobService]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7005,
                        --service=inkcell.v1.JobService]
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests: {cpu: 250m, memory: 256Mi}
            limits: {memory: 512Mi}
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
  name: job
  labels:
    app.kubernetes.io/name: inkcell-jobd
    app.kubernetes.io/component: job
spec:
  selector:
    app.kubernetes.io/name: inkcell-jobd
    app.kubernetes.io/component: job
  ports:
    - name: grpc
      port: 7005
      targetPort: grpc
      appProtocol: grpc
---
# A drain must not stop a ball mid-execution: stop the cell first (maxUnavailable 0).
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: job
spec:
  maxUnavailable: 0
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-jobd
      app.kubernetes.io/component: job
