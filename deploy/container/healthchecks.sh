#!/usr/bin/env bash
# Run each container's healthcheck at its own interval (compose's `healthcheck.interval`), for
# hosts without systemd: podman schedules healthchecks with systemd timers, and without them a
# container stays "starting" forever, so compose's `condition: service_healthy` never comes true.
#   deploy/container/healthchecks.sh &
set -u
declare -A interval_s next_run  # per container: its interval (0: it has no healthcheck), when it is due
while true; do
    now=$(date +%s)
    for name in $(podman ps --format '{{.Names}}' 2>/dev/null); do
        if [ -z "${interval_s[$name]:-}" ]; then
            interval_s[$name]=$(podman inspect "$name" --format \
                '{{if .Config.Healthcheck}}{{printf "%.0f" .Config.Healthcheck.Interval.Seconds}}{{else}}0{{end}}' \
                2>/dev/null || echo 0)
            next_run[$name]=$now
        fi
        if [ "${interval_s[$name]}" -gt 0 ] && [ "$now" -ge "${next_run[$name]}" ]; then
            next_run[$name]=$(( now + interval_s[$name] ))
            podman healthcheck run "$name" > /dev/null 2>&1 &
        fi
    done
    sleep 1
done
