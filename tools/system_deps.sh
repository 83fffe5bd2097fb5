#!/usr/bin/env bash
# System packages some tests need (Debian/Ubuntu), installed when missing:
#   chromium + chromium-driver   the web map's browser tests (tests/webmap)
#   gdal-bin                     ogrinfo reads the inventory as QGIS's GDAL would (tests/gis)
#   python3-qgis qgis-providers  the QGIS plugin's tests (qgis_plugin/tests)
# Without root or apt-get it only says what is missing: those tests then skip with a reason.
set -uo pipefail
want=(chromium chromium-driver gdal-bin python3-qgis qgis-providers)
missing=()
for p in "${want[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
  echo "system-deps: missing ${missing[*]} (not root or no apt-get): their tests will skip" >&2
  exit 0
fi
echo "system-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get update -qq && apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; }; then
  echo "system-deps: apt-get could not install ${missing[*]}: their tests will skip" >&2
fi
exit 0
