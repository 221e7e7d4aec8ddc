#!/bin/sh
# Leak check of the legcosim FMUs (fmus/dc_motor, fmus/leg_plant; FMI 2.0 and 3.0) under
# valgrind. Builds the FMUs into a temporary folder, compiles the C driver fmus/leakcheck.c
# (dlopen + plain FMI calls: no Python in the checked process) and runs, for each FMU,
# CYCLES instantiate / initialize (inputs set in initialization mode) / STEPS doStep /
# FMU-state get-serialize-deserialize-set / terminate / reset / free cycles with two
# instances, plus a refused instantiation token, a NaN input and a bad parameter value; and
# for an FMU with a Model Exchange interface (fmu.yaml states:, the leg plant) the same
# through it: setTime / inputs / setContinuousStates / getDerivatives / outputs /
# completedIntegratorStep per step (the calls of runner/fmu/me.py, an explicit Euler step
# between them), an event iteration, FMU states, a NaN state; each under
#     valgrind --leak-check=full --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=1
# Exit status 0: no leaks, no memory errors, every FMI call returned the expected status.
#
#   sh fmus/leakcheck.sh [CYCLES [STEPS]]        (defaults 200 and 2000)
#   PYTHON=path/to/python CC=cc sh fmus/leakcheck.sh
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
PYTHON=${PYTHON:-$root/.venv/bin/python}
CC=${CC:-gcc}
CYCLES=${1:-200}
STEPS=${2:-2000}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/leakcheck.XXXXXX")
trap 'rm -rf "$tmp"' EXIT INT TERM

command -v valgrind >/dev/null || { echo "leakcheck: valgrind not found" >&2; exit 2; }
headers=$("$PYTHON" -c "from legcosim.runner.fmu.make.build import fmi_headers_dir; print(fmi_headers_dir())")
"$CC" -std=c99 -D_DEFAULT_SOURCE -g -O1 -Wall -I "$here/common" -I "$headers" "$here/leakcheck.c" \
    -o "$tmp/leakcheck" -ldl -lm

# build, unzip, and write one line per FMU and interface:
# so version token in_vrs out_vrs params bad iparams cs|me:NX
cd "$root"
"$PYTHON" - "$tmp" <<'PY' > "$tmp/plan.txt"
import sys, zipfile
from pathlib import Path
import fmpy
from legcosim.runner import fmubuild
tmp = Path(sys.argv[1])
# per FMU: parameters set before initialization, and a value the model must refuse
# (Float64 parameters, Integer/Enumeration parameters, a value the model must refuse)
setup = {"dc_motor": ({}, {"start": 1}, ("J", -1.0)),
         "leg_plant": ({"damping": 0.1}, {"start": 1}, ("m1", -1.0))}
for src in fmubuild.fmu_sources():
    if src.name not in setup:
        continue
    for v in (2, 3):
        fmu = fmubuild.build_fmu(src, tmp / "fmus", v)
        d = tmp / fmu.stem
        zipfile.ZipFile(fmu).extractall(d)
        md = fmpy.read_model_description(str(fmu))
        plat = fmpy.platform if v == 2 else fmpy.platform_tuple
        vr = {x.name: x.valueReference for x in md.modelVariables}
        ins = ",".join(str(x.valueReference) for x in md.modelVariables if x.causality == "input")
        outs = ",".join(str(x.valueReference) for x in md.modelVariables if x.causality == "output")
        params, iparams, (bname, bval) = setup[src.name]
        ps = ",".join(f"{vr[k]}={val!r}" for k, val in params.items()) or "-"
        ips = ",".join(f"{vr[k]}={val!r}" for k, val in iparams.items()) or "-"
        for kind, mode in ((md.coSimulation, "cs"),
                           (md.modelExchange, f"me:{md.numberOfContinuousStates}")):
            if kind is None:  # (Model Exchange: the FMUs whose fmu.yaml names states)
                continue
            so = d / "binaries" / plat / (kind.modelIdentifier + fmpy.sharedLibraryExtension)
            print(so, v, md.guid, ins, outs, ps, f"{vr[bname]}={bval!r}", ips, mode)
PY

status=0
while read -r so version token ins outs params bad iparams mode; do
    name=$(basename "$(dirname "$(dirname "$(dirname "$so")")")")
    me=""
    [ "$mode" = cs ] || { me=$mode; name="$name (Model Exchange)"; }
    if valgrind -q --leak-check=full --show-leak-kinds=all \
            --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=1 \
            "$tmp/leakcheck" "$so" "$version" "$token" "$CYCLES" "$STEPS" "$ins" "$outs" \
            "$params" "$bad" "$iparams" ${me:+"$me"} > "$tmp/out.txt" 2> "$tmp/err.txt"; then
        echo "ok    $name: $(sed 's/^.*: FMI/FMI/' "$tmp/out.txt")"
    else
        echo "FAIL  $name"; cat "$tmp/out.txt" "$tmp/err.txt"; status=1
    fi
done < "$tmp/plan.txt"
exit $status
