#!/bin/sh
# Starts diversign on a BlueOS vehicle: the camera's RTP stream → hands → recognition → the
# interaction logic → ArduSub over MAVLink, with the console on $DIVERSIGN_PORT (every
# interface: BlueOS and Cockpit reach it through the vehicle's address). Controls need a token:
# $DIVERSIGN_TOKEN, or one made once and kept in $DIVERSIGN_DATA/token (printed in the log).
set -eu
DATA="${DIVERSIGN_DATA:-/data}"
mkdir -p "$DATA/recordings"
if [ -z "${DIVERSIGN_TOKEN:-}" ]; then
  if [ ! -s "$DATA/token" ]; then
    (umask 077; head -c 18 /dev/urandom | od -An -tx1 | tr -d ' \n' > "$DATA/token")
  fi
  DIVERSIGN_TOKEN="$(cat "$DATA/token")"
  echo "diversign: console token (from $DATA/token): $DIVERSIGN_TOKEN"
fi
VEHICLE="${DIVERSIGN_VEHICLE:-mavlink:tcpout:127.0.0.1:5777}"
# diversign runs as this shell's child, not exec'd: if it dies without its own neutral (SIGKILL,
# a crash, the OOM killer), the last stick it sent would stand until ArduSub's pilot-input timeout
# (3 s), so one neutral MANUAL_CONTROL goes out at once (docs/design.md §6). Signals for the
# container (docker stop: SIGTERM) are passed on; diversign's own ending of them is clean.
diversign run \
  --source "${DIVERSIGN_SOURCE:-rtp://0.0.0.0:5601}" \
  --vehicle "$VEHICLE" \
  --serve "${DIVERSIGN_BIND:-0.0.0.0}:${DIVERSIGN_PORT:-8642}" --token "$DIVERSIGN_TOKEN" \
  --record-root "$DATA/recordings" --name "${DIVERSIGN_NAME:-rov}" \
  "$@" &
child=$!
trap 'kill -TERM "$child" 2>/dev/null || :' TERM INT
trap 'kill -HUP "$child" 2>/dev/null || :' HUP
status=0
while :; do
  if wait "$child"; then status=0; else status=$?; fi
  # wait returns early when a trapped signal arrives: wait again while the child lives.
  kill -0 "$child" 2>/dev/null || break
done
case "$status" in
  # Ended by itself or by a signal it handles (HUP, INT, TERM): it left the vehicle neutral.
  0 | 1 | 2 | 129 | 130 | 143) ;;
  *)
    echo "diversign: the run died abnormally (exit status $status): sending the vehicle a neutral" >&2
    diversign vehicle neutral --vehicle "$VEHICLE" || true
    ;;
esac
exit "$status"
