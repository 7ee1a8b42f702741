# The motion service on the node with the cell's EtherCAT NIC: host network (the raw
# socket needs the NIC), NET_RAW + SYS_NICE (the only pod with any capability; the image's
# inkcell-motiond carries them as file capabilities, so allowPrivilegeEscalation stays
# true here), guaranteed QoS with whole CPUs (the static CPU manager gives the bus cycle
# exclusive cores), one replica and Recreate: two masters must never share a bus.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: motion
  labels:
    app.kubernetes.io/name: inkcell-motiond
    app.kubernetes.io/component: motion
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-motiond
      app.kubernetes.io/component: motion
  template:
    metadata:
      labels:
        app.kubernetes.io/name: inkcell-motiond
        app.kubernetes.io/component: motion
    spec:
      automountServiceAccountToken: false
      securityContext:
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      hostNetwork: true
      dnsPolicy: ClusterFirstWithHostNet
      nodeSelector:
        inkcell.io/ethercat: "true"
      tolerations:
        - key: inkcell.io/ethercat
          operator: Exists
          effect: NoSchedule
      # A new volume is empty: the directories the daemons expect beneath /data (the images
      # have them, a PersistentVolume does not).
      initContainers:
        - name: data-dirs
          image: inkcell-motiond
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
        - name: motion
          image: inkcell-motiond
          args:
            - --listen=0.0.0.0:7003
            - --data-dir=/data/motion
            - --plan-data=/data/planning
            - "--retention=trajectories:days=7,bytes=2G,lease_hours=1;executions:days=30,bytes=4G,lease_hours=1"
            - --bus=raw:eth1
            - --rt-priority=80
            - --tls-cert=/secrets/tls/server.pem
            - --tls-key=/secrets/tls/server.key
            - --tls-ca=/secrets/tls/ca.pem
            - --tokens=/secrets/tokens/tokens.txt
          ports:
            - name: grpc
              containerPort: 7003
          startupProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7003,
                        --service=inkcell.v1.MotionService]
            periodSeconds: 2
            timeoutSeconds: 5
            failureThreshold: 30
          readinessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7003,
                        --service=inkcell.v1.MotionService]
            periodSeconds: 10
            timeoutSeconds: 5
          livenessProbe:
            exec:
              command: [/usr/local/bin/inkcell-health-probe, --addr=127.0.0.1:7003,
                        --service=inkcell.v1.MotionService]
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests: {cpu: "2", memory: 1Gi}
            limits: {cpu: "2", memory: 1Gi}
          securityContext:
            runAsNonRoot: true
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: true
            capabilities:
              drop: [ALL]
              add: [NET_RAW, SYS_NICE]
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
  name: motion
  labels:
    app.kubernetes.io/name: inkcell-motiond
    app.kubernetes.io/component: motion
spec:
  selector:
    app.kubernetes.io/name: inkcell-motiond
    app.kubernetes.io/component: motion
  ports:
    - name: grpc
      port: 7003
      targetPort: grpc
      appProtocol: grpc
---
# A drain must not stop a ball mid-execution: stop the cell first (maxUnavailable 0).
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: motion
spec:
  maxUnavailable: 0
  selector:
    matchLabels:
      app.kubernetes.io/name: inkcell-motiond
      app.kubernetes.io/component: motion
