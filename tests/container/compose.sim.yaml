# The container test's override of deploy/compose.yaml (tests/container_test.sh): the motion
# service is inkcell-motiond-sim, the same daemon with the EtherCAT slave simulator inside
# (--bus sim, on virtual time), since the test machine has no EtherCAT NIC. Everything else,
# the network layout, the secrets and the volume, is the production file's.
services:
  motion:
    image: inkcell-motiond-sim:${INKCELL_TAG:-latest}
    command: ["--listen=0.0.0.0:${INKCELL_MOTION_PORT:-7003}", --data-dir=/data/motion,
              --plan-data=/data/planning, --bus=sim,
              --tls-cert=/secrets/tls/server.pem, --tls-key=/secrets/tls/server.key,
              --tls-ca=/secrets/tls/ca.pem, --tokens=/secrets/tokens/tokens.txt]
