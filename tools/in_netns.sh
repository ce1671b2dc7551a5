#!/usr/bin/env bash
# Runs a command inside a fresh private network namespace with only loopback up and
# multicast routed to it (DESIGN.md), with PHOMO_IN_NETNS=1 set; removes it afterwards.
# Needs root and iproute2.
set -euo pipefail
NS=phomo-$$
ip netns add "$NS"
trap 'ip netns del "$NS" 2>/dev/null || true' EXIT
ip -n "$NS" link set lo up
ip -n "$NS" link set lo multicast on
ip -n "$NS" route add 224.0.0.0/4 dev lo
ip netns exec "$NS" env PHOMO_IN_NETNS=1 "$@"
