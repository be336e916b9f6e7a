#!/usr/bin/env bash
# Render a report.html in headless Chromium with no network and save a screenshot, to check
# the page as a person would: the interactive (plotly) figures must load from the file alone.
#
#   tools/report_screenshot.sh REPORT.html OUT.png [WIDTH HEIGHT]
#
# Needs Chromium (Debian: apt-get install chromium). The network is cut twice: in a network
# namespace of its own where `unshare -n` works (root, or user namespaces), and in any case
# by Chromium's own flags (a dead proxy, every host name unresolvable). Prints how many
# plotly figures rendered (.js-plotly-plot elements holding an <svg>); exit 1 if none did.
set -euo pipefail
html=$(realpath "$1"); out=$(realpath -m "$2"); w=${3:-1400}; h=${4:-2400}
browser=$(command -v chromium || command -v chromium-browser || command -v google-chrome) || {
    echo "no chromium found (apt-get install chromium)" >&2; exit 2; }
profile=$(mktemp -d); trap 'rm -rf "$profile"' EXIT
wrap=()
if unshare -n true 2>/dev/null; then wrap=(unshare -n); fi
flags=(--headless=new --no-sandbox --disable-gpu "--user-data-dir=$profile" --no-first-run
       --proxy-server=127.0.0.1:9 "--host-resolver-rules=MAP * ~NOTFOUND" --hide-scrollbars
       --virtual-time-budget=20000 "--window-size=$w,$h")
"${wrap[@]}" "$browser" "${flags[@]}" --screenshot="$out" "file://$html" 2>/dev/null
dom=$("${wrap[@]}" "$browser" "${flags[@]}" --dump-dom "file://$html" 2>/dev/null)
plots=$(grep -o 'class="[^"]*js-plotly-plot' <<<"$dom" | wc -l)
svgs=$(grep -o '<svg class="main-svg"' <<<"$dom" | wc -l)
net=$([ ${#wrap[@]} -gt 0 ] && echo "own network namespace" || echo "chromium flags only")
echo "screenshot: $out; plotly figures: $plots, svg layers: $svgs (network cut: $net)"
[ "$plots" -gt 0 ] && [ "$svgs" -gt 0 ]
