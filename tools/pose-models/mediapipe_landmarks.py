#!/usr/bin/env python3
"""Reference landmarks from Google MediaPipe's own BlazePose pipeline, for the Rust port.

Runs `mediapipe.solutions.pose.Pose` (mediapipe==0.10.14, the last wheel that bundles the pose
models; model_complexity=1 = "full", the one bundled) on image files and writes JSON:

    {"mediapipe": "0.10.14", "model_complexity": 1, "mode": "image" | "video",
     "images": [{"file": basename, "width": W, "height": H, ["timestamp_s": t,]
                 ["landmarks": [{"name", "x_px", "y_px", "z", "visibility", "presence",
                                 "world_m": [x, y, z]}, ... 33 in MediaPipe's order]]}]}

"landmarks" is left out for an image where no pose was found. x_px = x * width and
y_px = y * height (MediaPipe's normalised image coordinates); z is MediaPipe's normalised depth
(same scale as x, origin at the hip centre); world_m is the world landmark in metres about the hip
centre.

Image mode (default): Pose(static_image_mode=True, model_complexity=1, smooth_landmarks=False,
enable_segmentation=False, min_detection_confidence=0.5): every image is detected afresh.
Video mode (`--video FPS`): the files are consecutive frames, Pose(static_image_mode=False,
smooth_landmarks=True, ...) tracks from frame to frame (the detector only when the pose is lost)
and smooths; frame i is given the timestamp i / FPS (MediaPipe's solution API itself always steps
33,333 us, i.e. 30 fps; this script sets the timestamp so that the smoothing sees FPS).

`Pose.process` clears each landmark's `presence`; this script runs the very same graph, side
packets and calculator options (a `Pose` subclass) but reads the outputs before that clearing, so
it can write presence, and it also observes the graph's detector-stage outputs (`pose_detection`,
`pose_rect_from_detection`, `pose_rect_from_landmarks`, and the landmark model's pose-present
score), printed to stderr and written to
`--stages-out`. `--check-official` also runs the unmodified `Pose` and checks that every x, y, z,
visibility and world landmark is identical.

    python3 -m venv /tmp/mp-venv
    /tmp/mp-venv/bin/pip install -r tools/pose-models/requirements-mediapipe.txt
    /tmp/mp-venv/bin/python tools/pose-models/mediapipe_landmarks.py --check-official \\
        --out crates/limbfuse_pose/tests/data/mediapipe/screenshots.json \\
        docs/screenshots/{avatar,balloons,rehab}.png
"""

import argparse
import json
import os
import sys

import cv2
import mediapipe as mp
import numpy as np
from mediapipe.python.solution_base import SolutionBase

MODEL_COMPLEXITY = 1
NAMES = [lm.name.lower() for lm in mp.solutions.pose.PoseLandmark]
assert len(NAMES) == 33 and NAMES[0] == "nose" and NAMES[32] == "right_foot_index"


def pose_kwargs(video):
    return dict(
        static_image_mode=not video,
        model_complexity=MODEL_COMPLEXITY,
        smooth_landmarks=video,
        enable_segmentation=False,
        min_detection_confidence=0.5,
    )


class PoseWithStages(mp.solutions.pose.Pose):
    """`mediapipe.solutions.pose.Pose`, same graph and settings, that keeps `presence` and also
    observes the detector-stage output streams."""

    STAGES = ["pose_detection", "pose_rect_from_detection", "pose_rect_from_landmarks"]
    # Internal stream of the expanded graph: the landmark model's pose-present score (sigmoid of
    # its pose-flag output), thresholded at min_tracking_confidence.
    PRESENCE_SCORE = ("poselandmarkbyroicpu__tensorstoposelandmarksandsegmentation__"
                      "pose_presence_score")

    def __init__(self, static_image_mode, model_complexity, smooth_landmarks, enable_segmentation,
                 min_detection_confidence, smooth_segmentation=True, min_tracking_confidence=0.5):
        # The same arguments Pose.__init__ passes (mediapipe 0.10.14), plus more outputs.
        SolutionBase.__init__(
            self,
            binary_graph_path=mp.solutions.pose._BINARYPB_FILE_PATH,
            side_inputs={
                "model_complexity": model_complexity,
                "smooth_landmarks": smooth_landmarks and not static_image_mode,
                "enable_segmentation": enable_segmentation,
                "smooth_segmentation": smooth_segmentation and not static_image_mode,
                "use_prev_landmarks": not static_image_mode,
            },
            calculator_params={
                "posedetectioncpu__TensorsToDetectionsCalculator.min_score_thresh":
                    min_detection_confidence,
                "poselandmarkbyroicpu__tensorstoposelandmarksandsegmentation__"
                "ThresholdingCalculator.threshold": min_tracking_confidence,
            },
            outputs=["pose_landmarks", "pose_world_landmarks", "segmentation_mask"] + self.STAGES
            + [self.PRESENCE_SCORE],
        )

    def process(self, image):
        return SolutionBase.process(self, {"image": image})


def set_timestamp(solution, timestamp_us):
    # SolutionBase.process adds 33,333 us before sending the frame.
    solution._simulated_timestamp = timestamp_us - 33333


def f32(v):
    """A float32 value as the shortest decimal that reads back to it."""
    return float(str(np.float32(v)))


def read_rgb(path):
    bgr = cv2.imread(path, cv2.IMREAD_COLOR)
    if bgr is None:
        sys.exit(f"cannot read image {path}")
    return np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def landmarks_json(res, width, height):
    out = []
    lms = res.pose_landmarks.landmark
    wlms = res.pose_world_landmarks.landmark
    assert len(lms) == 33 and len(wlms) == 33
    for name, lm, w in zip(NAMES, lms, wlms):
        e = {
            "name": name,
            "x_px": round(lm.x * width, 4),
            "y_px": round(lm.y * height, 4),
            "z": f32(lm.z),
            "visibility": f32(lm.visibility),
        }
        if lm.HasField("presence"):
            e["presence"] = f32(lm.presence)
        e["world_m"] = [f32(w.x), f32(w.y), f32(w.z)]
        out.append(e)
    return out


def rect_json(r, width, height):
    return {
        "x_center_px": round(r.x_center * width, 4),
        "y_center_px": round(r.y_center * height, 4),
        "width_px": round(r.width * width, 4),
        "height_px": round(r.height * height, 4),
        "rotation_rad": f32(r.rotation),
    }


def stages_json(res, width, height):
    s = {}
    d = res.pose_detection
    if d is not None:
        bb = d.location_data.relative_bounding_box
        s["detection"] = {
            "score": f32(d.score[0]) if d.score else None,
            "box_px": [round(bb.xmin * width, 4), round(bb.ymin * height, 4),
                       round(bb.width * width, 4), round(bb.height * height, 4)],
            # BlazePose detector keypoints: hip centre, full-body circle point, shoulder centre,
            # upper-body circle point.
            "keypoints_px": [[round(k.x * width, 4), round(k.y * height, 4)]
                             for k in d.location_data.relative_keypoints],
        }
    score = getattr(res, PoseWithStages.PRESENCE_SCORE)
    if score is not None:
        s["pose_presence_score"] = f32(score)
    if res.pose_rect_from_detection is not None:
        s["roi_from_detection"] = rect_json(res.pose_rect_from_detection, width, height)
    if res.pose_rect_from_landmarks is not None:
        s["roi_from_landmarks"] = rect_json(res.pose_rect_from_landmarks, width, height)
    return s


def same_as_official(res, off):
    if (res.pose_landmarks is None) != (off.pose_landmarks is None):
        return False
    if res.pose_landmarks is None:
        return True
    for a, b in zip(res.pose_landmarks.landmark, off.pose_landmarks.landmark):
        if (a.x, a.y, a.z, a.visibility) != (b.x, b.y, b.z, b.visibility):
            return False
    for a, b in zip(res.pose_world_landmarks.landmark, off.pose_world_landmarks.landmark):
        if (a.x, a.y, a.z) != (b.x, b.y, b.z):
            return False
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("images", nargs="+")
    ap.add_argument("--video", type=float, metavar="FPS",
                    help="treat the files as consecutive video frames at FPS")
    ap.add_argument("--out", help="JSON output file (default: stdout)")
    ap.add_argument("--stages-out", help="also write the detector-stage outputs as JSON here")
    ap.add_argument("--check-official", action="store_true",
                    help="also run the unmodified mediapipe Pose and require identical output")
    args = ap.parse_args()
    video = args.video is not None
    if video and not args.video > 0:
        sys.exit("--video FPS must be > 0")

    pose = PoseWithStages(**pose_kwargs(video))
    official = mp.solutions.pose.Pose(**pose_kwargs(video)) if args.check_official else None

    images, stages = [], []
    for i, path in enumerate(args.images):
        rgb = read_rgb(path)
        height, width = rgb.shape[:2]
        entry = {"file": os.path.basename(path), "width": width, "height": height}
        if video:
            ts_us = round(i * 1e6 / args.video)
            entry["timestamp_s"] = ts_us / 1e6
            set_timestamp(pose, ts_us)
            if official is not None:
                set_timestamp(official, ts_us)
        res = pose.process(rgb)
        if official is not None and not same_as_official(res, official.process(rgb)):
            sys.exit(f"{path}: output differs from the unmodified mediapipe Pose")
        if res.pose_landmarks is not None:
            entry["landmarks"] = landmarks_json(res, width, height)
        images.append(entry)
        st = {"file": entry["file"], **stages_json(res, width, height)}
        stages.append(st)
        print(f"{entry['file']}: pose {'found' if 'landmarks' in entry else 'NOT found'}; "
              f"stages {json.dumps({k: v for k, v in st.items() if k != 'file'})}",
              file=sys.stderr)

    doc = {"mediapipe": mp.__version__, "model_complexity": MODEL_COMPLEXITY,
           "mode": "video" if video else "image", "images": images}
    text = json.dumps(doc, indent=1) + "\n"
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    if args.stages_out:
        sdoc = {"mediapipe": mp.__version__, "model_complexity": MODEL_COMPLEXITY,
                "mode": doc["mode"], "images": stages}
        with open(args.stages_out, "w") as f:
            f.write(json.dumps(sdoc, indent=1) + "\n")


if __name__ == "__main__":
    main()
