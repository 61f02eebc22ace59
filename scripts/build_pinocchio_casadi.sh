#!/usr/bin/env bash
# Build the pinocchio.casadi add-on (CasADi SX bindings of Pinocchio) for PyPI's pin wheel.
#
# PyPI's `pin` wheels do not contain `pinocchio.casadi`; biped_opt then uses its builtin symbolic
# backend.  This script compiles the bindings from the `pin` sdist and packs them as a small
# add-on wheel (`pin_casadi-<version>-...whl`) to install next to `pin==<version>` and
# `casadi==<casadi version>`.  It takes about 50 minutes on 2 cores and ~5 GB of RAM per compiler
# process.  Never run in CI (CI installs a prebuilt add-on).
#
# Usage:
#   scripts/build_pinocchio_casadi.sh [--workdir DIR] [--python PY] [--jobs N] [--install]
#                                     [--full]
#     --workdir DIR  build directory (default: ./build-pinocchio-casadi); about 10 GB free needed
#     --python PY    interpreter of the environment the add-on is for (default: python3); the
#                    build venv is created with it, so the ABI tag matches
#     --jobs N       parallel compile jobs (default: 2; each needs ~5 GB RAM)
#     --install      pip-install the add-on (with pin and casadi pinned) into PY's environment
#     --full         instead of the add-on, build a complete pin wheel with CasADi support
#                    (`pip wheel --no-build-isolation`, about 74 minutes on 2 cores)
#
# Needs: a C++ compiler (g++), make, patch, Python >= 3.10 with venv; network access to the
# package index.  Tested setup: CPython 3.11, x86_64, Debian 12.
set -euo pipefail

PIN_VERSION="4.1.0"
CASADI_VERSION="3.8.2"
workdir="$(pwd)/build-pinocchio-casadi"
python_bin="python3"
jobs=2
do_install=0
full=0

while [ $# -gt 0 ]; do
  case "$1" in
    --workdir) workdir="$2"; shift 2 ;;
    --python) python_bin="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --install) do_install=1; shift ;;
    --full) full=1; shift ;;
    -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
    *) echo "unknown option: $1 (see --help)" >&2; exit 2 ;;
  esac
done

if [ -n "${CI:-}" ]; then
  echo "refusing to run in CI (CI=$CI): this build takes ~50 minutes; CI installs a prebuilt add-on" >&2
  exit 1
fi
# (cmake itself comes from the build venv: pip's cmake)
for tool in g++ make patch tar; do
  command -v "$tool" >/dev/null || { echo "missing build tool: $tool" >&2; exit 1; }
done

mkdir -p "$workdir"
workdir="$(cd "$workdir" && pwd)"
venv="$workdir/venv"
echo "== work directory: $workdir"

# ---- 1. build venv -------------------------------------------------------------------------------
if [ ! -x "$venv/bin/python" ]; then
  "$python_bin" -m venv "$venv"
fi
py="$venv/bin/python"
"$py" -m pip install -q --upgrade pip
"$py" -m pip install -q \
  "cmeel[build]" "cmeel-boost~=1.90.0" "cmeel-urdfdom[build]>=6" "example-robot-data>=4.4.0" \
  "coal[build]>=3.0.3,<4" "libpinocchio==$PIN_VERSION" eigenpy "casadi==$CASADI_VERSION" \
  scipy numpy jrl-cmakemodules pybind11 cmake wheel
sitepackages="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
export PATH="$venv/bin:$PATH"

# ---- 2. the sdist, from the index's simple page, sha256 checked ----------------------------------
sdist="$workdir/pin-$PIN_VERSION.tar.gz"
if [ ! -f "$sdist" ]; then
  "$py" - "$PIN_VERSION" "$sdist" <<'PYEOF'
import hashlib
import os
import re
import sys
from urllib.parse import urljoin, urldefrag

from pip._internal.network.session import PipSession

version, target = sys.argv[1], sys.argv[2]
index = os.environ.get("PIP_INDEX_URL", "https://pypi.org/simple").rstrip("/")
page_url = f"{index}/pin/"
session = PipSession()
page = session.get(page_url, headers={"Accept": "text/html"})
page.raise_for_status()
name = f"pin-{version}.tar.gz"
links = [h for h in re.findall(r'href="([^"]+)"', page.text) if name in h]
if not links:
    sys.exit(f"{name} is not listed on {page_url}")
url, fragment = urldefrag(urljoin(page_url, links[0].replace("&amp;", "&")))
expected = dict(p.split("=", 1) for p in fragment.split("&") if "=" in p).get("sha256")
if not expected:
    sys.exit(f"the index gives no sha256 for {name}; refusing to use an unchecked file")
data = session.get(url)
data.raise_for_status()
digest = hashlib.sha256(data.content).hexdigest()
if digest != expected:
    sys.exit(f"sha256 mismatch for {name}: got {digest}, index says {expected}")
with open(target, "wb") as fh:
    fh.write(data.content)
print(f"downloaded {name} ({len(data.content)} bytes, sha256 ok)")
PYEOF
fi

src="$workdir/pin-$PIN_VERSION"
if [ ! -d "$src" ]; then
  tar -xzf "$sdist" -C "$workdir"
fi

# ---- 3. patches: RPATH to the casadi wheel's library, casadi dependency ---------------------------
bindings_cmake="$src/bindings/python/CMakeLists.txt"
marker="# biped_opt: RPATH to the casadi wheel"
if ! grep -qF "$marker" "$bindings_cmake"; then
  cat >> "$bindings_cmake" <<'CMAKEEOF'

# biped_opt: RPATH to the casadi wheel (site-packages/casadi) so that the module finds
# libcasadi without `import casadi` first.
if(TARGET ${PYWRAP}_casadi)
  set_property(TARGET ${PYWRAP}_casadi APPEND PROPERTY INSTALL_RPATH "$ORIGIN/../../../../../casadi")
endif()
CMAKEEOF
fi
"$py" - "$src/pyproject.toml" "$CASADI_VERSION" <<'PYEOF'
import re
import sys

path, casadi_version = sys.argv[1], sys.argv[2]
text = open(path).read()
dep = f'"casadi == {casadi_version}"'
if dep not in text:
    start = re.search(r"^\[project\]\s*$", text, flags=re.M)
    if start is None:
        sys.exit(f"no [project] table in {path}")
    nxt = re.search(r"^\[", text[start.end():], flags=re.M)
    end = start.end() + nxt.start() if nxt else len(text)
    m = re.search(r"^dependencies\s*=\s*\[", text[start.end():end], flags=re.M)
    if m is None:
        sys.exit(f"no static [project].dependencies list in {path}; add {dep} by hand")
    at = start.end() + m.end()
    text = text[:at] + dep + ", " + text[at:]
    open(path, "w").write(text)
print("pyproject.toml depends on", dep)
PYEOF

# ---- 4. environment of the cmeel build -------------------------------------------------------------
build_root="$workdir/cmeel"
mkdir -p "$build_root"
export CMEEL_JOBS="$jobs"
export CMEEL_RUN_TESTS=OFF
export CMEEL_TEMP_DIR="$build_root"
export CMEEL_CMAKE_ARGS="-DBUILD_WITH_CASADI_SUPPORT=ON -Dcasadi_DIR=$sitepackages/casadi/cmake -DBUILD_EXAMPLES=OFF -DBUILD_BENCHMARK=OFF -DBUILD_UTILS=OFF -DGENERATE_PYTHON_STUBS=OFF -Dpybind11_DIR=$sitepackages/pybind11/share/cmake/pybind11"

if [ "$full" = 1 ]; then
  # a complete pin wheel with pinocchio.casadi (cmeel runs configure, build and install)
  (cd "$src" && "$py" -m pip wheel --no-build-isolation --no-deps -w "$workdir/dist" .)
  echo "== wheel(s) in $workdir/dist:"
  ls -1 "$workdir/dist"
  if [ "$do_install" = 1 ]; then
    "$python_bin" -m pip install "casadi==$CASADI_VERSION" "$workdir/dist"/pin-"$PIN_VERSION"-*.whl
  fi
  exit 0
fi

# ---- 5. configure exactly as cmeel does, then build only the CasADi bindings ----------------------
# The build tree gets the install RPATH directly (CMAKE_BUILD_WITH_INSTALL_RPATH), so the module can
# be packed without a full install.
export CMEEL_CMAKE_ARGS="$CMEEL_CMAKE_ARGS -DCMAKE_BUILD_WITH_INSTALL_RPATH=ON"
bld="$build_root/bld"
if [ ! -f "$bld/CMakeCache.txt" ]; then
  (cd "$src" && "$py" - <<'PYEOF'
from pathlib import Path
from subprocess import check_call

from cmeel.config import cmeel_config
from cmeel.consts import CMEEL_PREFIX
from cmeel.metadata import Metadata
from cmeel.utils import patch

metadata = Metadata()
patch()
install = cmeel_config.temp_dir / "whl" / CMEEL_PREFIX
env = cmeel_config.get_configure_env()
args = cmeel_config.get_configure_args(
    metadata.conf, install, metadata.deprecate_build_system("configure-args", []), env, False
)
source = metadata.deprecate_build_system("source", ".")
check_call(["cmake", "-S", source, "-B", str(Path(cmeel_config.temp_dir) / "bld"), *args], env=env)
PYEOF
  )
fi
cmake --build "$bld" --target pinocchio_pywrap_casadi -j"$jobs"

so="$(find "$bld" -name 'pinocchio_pywrap_casadi*.so' -print -quit)"
init="$(find "$src/bindings/python" -path '*pinocchio/casadi/__init__.py' -print -quit)"
if [ -z "$so" ] || [ -z "$init" ]; then
  echo "build finished but the module ($so) or pinocchio/casadi/__init__.py ($init) is missing" >&2
  exit 1
fi
if command -v readelf >/dev/null; then
  if ! readelf -d "$so" | grep -E 'R(UN)?PATH' | grep -q 'casadi'; then
    echo "warning: $so has no RPATH entry to the casadi wheel; import casadi before pinocchio.casadi" >&2
  fi
fi

# ---- pack the add-on wheel ---------------------------------------------------------------------------
mkdir -p "$workdir/dist"
"$py" - "$so" "$init" "$workdir/dist" "$PIN_VERSION" "$CASADI_VERSION" <<'PYEOF'
import base64
import hashlib
import platform
import sys
import sysconfig
import zipfile
from pathlib import Path

so, init, dist, pin_version, casadi_version = sys.argv[1:6]
pyver = f"{sys.version_info.major}.{sys.version_info.minor}"
tag_py = f"cp{sys.version_info.major}{sys.version_info.minor}"
libc, libc_version = platform.libc_ver()
if libc != "glibc":
    sys.exit(f"unsupported C library {libc!r}; this script packs glibc (manylinux-style) wheels")
major, minor = libc_version.split(".")[:2]
plat = f"manylinux_{major}_{minor}_{platform.machine()}"
site = f"cmeel.prefix/lib/python{pyver}/site-packages/pinocchio"
name = f"pin_casadi-{pin_version}"
files = {
    f"{site}/{Path(so).name}": Path(so).read_bytes(),
    f"{site}/casadi/__init__.py": Path(init).read_bytes(),
    f"{name}.dist-info/METADATA": (
        "Metadata-Version: 2.1\nName: pin-casadi\n"
        f"Version: {pin_version}\n"
        f"Summary: pinocchio.casadi built from the pin {pin_version} sdist, add-on for PyPI's pin\n"
        f"Requires-Python: >={pyver},<{sys.version_info.major}.{sys.version_info.minor + 1}\n"
        f"Requires-Dist: pin == {pin_version}\nRequires-Dist: casadi == {casadi_version}\n"
    ).encode(),
    f"{name}.dist-info/WHEEL": (
        "Wheel-Version: 1.0\nGenerator: biped_opt build_pinocchio_casadi.sh\n"
        f"Root-Is-Purelib: false\nTag: {tag_py}-{tag_py}-{plat}\n"
    ).encode(),
    f"{name}.dist-info/top_level.txt": b"\n",
}
record = []
for path, data in files.items():
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    record.append(f"{path},sha256={digest},{len(data)}")
record.append(f"{name}.dist-info/RECORD,,")
files[f"{name}.dist-info/RECORD"] = ("\n".join(record) + "\n").encode()
out = Path(dist) / f"{name}-{tag_py}-{tag_py}-{plat}.whl"
with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
    for path, data in files.items():
        info = zipfile.ZipInfo(path)
        info.external_attr = (0o755 if path.endswith(".so") else 0o644) << 16
        info.compress_type = zipfile.ZIP_DEFLATED
        zf.writestr(info, data)
print(out)
PYEOF

wheel="$(ls -1t "$workdir"/dist/pin_casadi-"$PIN_VERSION"-*.whl | head -n 1)"
echo "== add-on wheel: $wheel"
echo "   install with: pip install pin==$PIN_VERSION casadi==$CASADI_VERSION $wheel"
if [ "$do_install" = 1 ]; then
  "$python_bin" -m pip install "pin==$PIN_VERSION" "casadi==$CASADI_VERSION" "$wheel"
  "$python_bin" -c "import pinocchio.casadi as cpin; print('pinocchio.casadi OK:', cpin.__version__)"
fi
