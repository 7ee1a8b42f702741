# The planning service: reads the scan service's results, writes /data/planning.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planning
  labels:
    app.kubernetes.io/name: inkcell-pland
    app.kubernetes.io/component: planning
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-pland
      app.kubernetes.io/component: planning
  template:
    metadata:
      labels:
        app.kubernetes.io/name: inkcell-pland
        app.kubernetes.io/component: planning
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
          image: inkcell-pland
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
        - name: planning
          image: inkcell-pland
          args:
            - --listen=0.0.0.0:7002
            - --data-dir=/data/planning
            - --scan-data=/data/scan
            - "--retention=plans:days=7,bytes=1G,lease_hours=1"
            - --tls-cert=/secrets/tls/server.pem
            - --tls-key=/secrets/tls/server.key
            - --tls-ca=/secrets/tls/ca.pem
            - --tokens=/secrets/tokens/tokens.txt
          ports:
            - name: grpc
              containerPort: 7002
          startupProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7002,
                        --service=inkcell.v1.PlanningService]
            periodSeconds: 2
            timeoutSeconds: 5
            failureThreshold: 30
          readinessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7002,
                        --service=inkcell.v1.PlanningService]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7002,
                        --service=inkcell.v1.PlanningService]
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
  name: planning
  labels:
    app.kubernetes.io/name: inkcell-pland
    app.kubernetes.io/component: planning
spec:
  selector:
    app.kubernetes.io/name: inkcell-pland
    app.kubernetes.io/component: planning
  ports:
    - name: grpc
      port: 7002
      targetPort: grpc
      appProtocol: grpc
---
# One replica; a drain may move it.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: planning
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-pland
      app.kubernetes.io/component: planning
