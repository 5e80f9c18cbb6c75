#!/usr/bin/env bash
# Fetch the upstream BlazePose .tflite files with the ordinary package clients (pip, npm)
# and unpack the three that convert.py needs into DEST (default: ./upstream).
#   pose_detection.tflite, pose_landmark_full.tflite: PyPI mediapipe==0.10.14 (cp311 manylinux wheel)
#   pose_landmark_lite.tflite:                        npm @mediapipe/pose@0.5.1675469404
# convert.py checks every file's sha256 before converting.
set -euo pipefail
DEST=${1:-upstream}
PYTHON=${PYTHON:-python3}
mkdir -p "$DEST"
DEST=$(cd "$DEST" && pwd)
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

"$PYTHON" -m pip download --no-deps mediapipe==0.10.14 --python-version 3.11 --only-binary=:all: \
  --platform manylinux_2_17_x86_64 -d "$TMP"
(cd "$TMP" && npm pack @mediapipe/pose@0.5.1675469404)

"$PYTHON" - "$TMP" "$DEST" <<'PY'
import glob, shutil, sys, tarfile, zipfile
tmp, dest = sys.argv[1], sys.argv[2]
whl, = glob.glob(f"{tmp}/mediapipe-0.10.14-*.whl")
with zipfile.ZipFile(whl) as z:
    for member in ("mediapipe/modules/pose_detection/pose_detection.tflite",
                   "mediapipe/modules/pose_landmark/pose_landmark_full.tflite"):
        with z.open(member) as src, open(f"{dest}/{member.rsplit('/', 1)[1]}", "wb") as out:
            shutil.copyfileobj(src, out)
with tarfile.open(f"{tmp}/mediapipe-pose-0.5.1675469404.tgz") as t:
    with t.extractfile("package/pose_landmark_lite.tflite") as src, \
            open(f"{dest}/pose_landmark_lite.tflite", "wb") as out:
        shutil.copyfileobj(src, out)
PY
(cd "$DEST" && sha256sum pose_detection.tflite pose_landmark_full.tflite pose_landmark_lite.tflite)
