#!/usr/bin/env bash
# Install the Debian packages named on the command line that are missing, when this machine can
# (root, or passwordless sudo, and apt-get); otherwise say what is missing and go on: the pictures
# then fall back to matplotlib and the browser test skips (README, "System packages").
set -uo pipefail
missing=()
for pkg in "$@"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null; then
    echo "note: no apt-get here; missing Debian packages: ${missing[*]} (see README, System packages)" >&2
    exit 0
fi
if [ "$(id -u)" -eq 0 ]; then sudo=(); elif sudo -n true 2>/dev/null; then sudo=(sudo -n); else
    echo "note: cannot install ${missing[*]} without root (see README, System packages)" >&2
    exit 0
fi
echo "installing Debian packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
if ! { "${sudo[@]}" apt-get update -qq && "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"; } >/tmp/tracktrav-apt.log 2>&1; then
    echo "note: apt-get could not install ${missing[*]} (log: /tmp/tracktrav-apt.log); going on without them" >&2
fi
exit 0
