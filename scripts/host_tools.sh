#!/usr/bin/env bash
# Host tools some tests need beyond the venv: iptables for the network-namespace test (random
# packet loss, test/system/test_netns.py). Installed from Debian's packages only when running as root
# with apt-get available and the tool missing; otherwise says why and leaves the machine alone
# (the test then skips with that reason). Never fails the caller.
set -uo pipefail
if command -v iptables >/dev/null 2>&1; then exit 0; fi
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "host_tools.sh: iptables missing (not root or no apt-get); the netns test will skip"
    exit 0
fi
echo "host_tools.sh: installing iptables from Debian's packages (for the netns test)"
if ! DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends iptables \
        >/tmp/host_tools-apt.log 2>&1; then
    echo "host_tools.sh: apt-get install iptables failed (/tmp/host_tools-apt.log);" \
         "the netns test will skip"
fi
exit 0
